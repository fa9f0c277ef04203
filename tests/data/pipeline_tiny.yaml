# A tiny recipe for tests/integration/test_pipeline.py: every stage kind, in the small
# scene of tests/data/four_cases.yaml, with settings like tests/integration/test_datagen.py's.
# Paths are relative to the repository root (where the test runs it).
version: 1
stages:
  - name: scenes
    kind: scenes
    extra: [4, 4]
  - name: pretrain
    kind: pretrain
    scenes: [tests/data/four_cases.yaml]
    views: 2
    epochs: 1
    workers: 1
    seed: 0
  - name: data
    kind: datagen
    scenes: [tests/data/four_cases.yaml]
    samples: 12
    rounds: 2
    views_per_step: 1
    epochs: 2
    batch_episodes: 1
    encoder: pretrain
    workers: 1
    seed: 3
  - name: train
    kind: train
    data: [data]
    encoder: pretrain
    epochs: 2
    colour_copies: 0
    seed: 0
  - name: eval_learned
    kind: evaluate
    policy: learned
    model: train
    scenes: [tests/data/four_cases.yaml]
    episodes: 2
    workers: 1
    seed: 0
  - name: eval_expert
    kind: evaluate
    policy: expert
    scenes: [tests/data/four_cases.yaml]
    episodes: 2
    workers: 1
    seed: 0
  - name: table
    kind: table
    reports: [eval_learned, eval_expert]
