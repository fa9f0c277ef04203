# A lead of the generalisation work (docs/experiments.md): the default recipe's shape, its
# extra scenes replaced by 48 scenes of the varied style (each its own style), every data
# flight lit by a random light half the time and flown with a camera off its nominal half
# the time, and, as the default recipe does, every encoder view and data flight made
# through a camera drawn among the ideal render and the AI-deck's HALF frame (monochrome or
# colour). The model is judged beside train and novel on the held-out wild set and the lab,
# through the ideal camera and the deck's monochrome frame, and chosen on a selection set
# of varied scenes no stage trains on. Run it with
# `python -m tools.pipeline --out runs/NAME --config configs/pipeline-varied.yaml`.
version: 1
stages:
  - name: scenes_varied
    kind: scenes
    extra: [200, 247]
    style: varied
  - name: scenes_select
    kind: scenes
    extra: [400, 409]
    style: varied
  - name: pretrain
    kind: pretrain
    camera: [ideal, aideck-mono-half, aideck-color-half]
    scenes: [train, scenes_varied]
    views: 4000
    epochs: 8
    seed: 0
  - name: datagen_train
    kind: datagen
    camera: [ideal, aideck-mono-half, aideck-color-half]
    scenes: [train]
    samples: 8000
    encoder: pretrain
    relight: 0.5
    camera_jitter: 0.5
    workers: 2
    seed: 0
  - name: datagen_varied
    kind: datagen
    camera: [ideal, aideck-mono-half, aideck-color-half]
    scenes: [scenes_varied]
    samples: 1000
    encoder: pretrain
    relight: 0.5
    camera_jitter: 0.5
    workers: 2
    seed: 1
  - name: train_union
    kind: train
    data: [datagen_train, datagen_varied]
    encoder: pretrain
    seed: 0
  - name: datagen_iteration
    kind: datagen
    camera: [ideal, aideck-mono-half, aideck-color-half]
    scenes: [train, scenes_varied]
    samples: 300
    rounds: 1
    network: train_union
    encoder: pretrain
    relight: 0.5
    camera_jitter: 0.5
    workers: 2
    seed: 4
  - name: train
    kind: train
    data: [datagen_train, datagen_varied, datagen_iteration]
    encoder: pretrain
    seed: 0
  - name: eval_learned_select
    kind: evaluate
    policy: learned
    model: train
    scenes: [scenes_select]
    episodes: 100
    camera: aideck-mono-half
    seed: 0
  - name: eval_learned_train
    kind: evaluate
    policy: learned
    model: train
    scenes: [train]
    episodes: 200
    seed: 0
  - name: eval_learned_novel
    kind: evaluate
    policy: learned
    model: train
    scenes: [novel]
    episodes: 200
    seed: 0
  - name: eval_learned_wild
    kind: evaluate
    policy: learned
    model: train
    scenes: [wild]
    episodes: 200
    seed: 0
  - name: eval_learned_novel_mono_half
    kind: evaluate
    policy: learned
    model: train
    scenes: [novel]
    episodes: 200
    camera: aideck-mono-half
    seed: 0
  - name: eval_learned_wild_mono_half
    kind: evaluate
    policy: learned
    model: train
    scenes: [wild]
    episodes: 200
    camera: aideck-mono-half
    seed: 0
  - name: eval_learned_lab
    kind: evaluate
    policy: learned
    model: train
    scenes: [lab]
    episodes: 50
    seed: 0
  - name: eval_expert_wild
    kind: evaluate
    policy: expert
    scenes: [wild]
    episodes: 200
    seed: 0
  - name: table1
    kind: table
    reports:
      - eval_learned_select
      - eval_learned_train
      - eval_learned_novel
      - eval_learned_novel_mono_half
      - eval_learned_wild
      - eval_learned_wild_mono_half
      - eval_learned_lab
      - eval_expert_wild
