# An open floor with nothing on it: the scene for proving the loop.
version: 1
name: empty
geofence:          # no walls: a 40 m x 40 m hall, 4 m high
  min_m: [-20.0, -20.0, 0.0]
  max_m: [20.0, 20.0, 4.0]
  margin_m: 0.2
