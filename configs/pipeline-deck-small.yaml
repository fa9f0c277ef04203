# A small lead of the generalisation work (docs/experiments.md): DAgger data on the training
# scenes recorded through the AI-deck's monochrome frame (sim/aideck_sensor.py), with the
# shipped encoder, and its model judged on novel through that camera and through the ideal
# one. `python -m tools.pipeline --out runs/NAME --config configs/pipeline-deck-small.yaml`.
version: 1
stages:
  - name: datagen_deck
    kind: datagen
    scenes: [train]
    samples: 2500
    camera: aideck-mono
    workers: 2
    seed: 0
  - name: train
    kind: train
    data: [datagen_deck]
    seed: 0
  - name: eval_learned_novel_deck
    kind: evaluate
    policy: learned
    model: train
    scenes: [novel]
    episodes: 200
    camera: aideck-mono
    seed: 0
  - name: eval_learned_novel
    kind: evaluate
    policy: learned
    model: train
    scenes: [novel]
    episodes: 200
    seed: 0
