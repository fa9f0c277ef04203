# An open floor with nothing on it: the scene for proving the loop.
version: 1
name: empty
