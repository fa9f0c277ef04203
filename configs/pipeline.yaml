# The recipe of the shipped model (perception/models/learned.pt) and its Table 1, for
# `python -m tools.pipeline --out runs/NAME` (format: tools/pipeline_recipe.py and the
# README's "The learning pipeline in one command"). Every encoder view and data flight is
# made through one camera model drawn among the ideal render and the AI-deck's whole array
# binned to 162 x 162 (HALF) through its monochrome or its colour sensor
# (docs/aideck-camera.md), so that the network flies the frame a deck streams. The model is
# judged on train and novel through the ideal camera and both deck sensors, on wild (ideal
# and monochrome) and on the lab. It gives the commands of perception/models/pipeline.json
# (its run was runs/p6), each stage's outputs under runs/NAME/STAGE/: the encoder
# pretrained here is the one the data runs and trainings use, and the evaluations fly the
# model trained here.
version: 1
stages:
  - name: pretrain
    kind: pretrain
    scenes: [train]
    views: 4000
    epochs: 8
    camera: [ideal, aideck-mono-half, aideck-color-half]
    seed: 0
  - name: datagen_train
    kind: datagen
    scenes: [train]
    samples: 16000
    encoder: pretrain
    workers: 2
    camera: [ideal, aideck-mono-half, aideck-color-half]
    seed: 0
  - name: scenes_extra
    kind: scenes
    extra: [4, 11]
  - name: scenes_extra2
    kind: scenes
    extra: [12, 19]
  - name: datagen_extra
    kind: datagen
    scenes: [scenes_extra]
    samples: 4000
    encoder: pretrain
    workers: 2
    camera: [ideal, aideck-mono-half, aideck-color-half]
    seed: 1
  - name: datagen_extra2
    kind: datagen
    scenes: [scenes_extra2]
    samples: 4000
    encoder: pretrain
    workers: 2
    camera: [ideal, aideck-mono-half, aideck-color-half]
    seed: 2
  - name: train_union_extra2
    kind: train
    data: [datagen_train, datagen_extra, datagen_extra2]
    encoder: pretrain
    seed: 0
  - name: datagen_iteration
    kind: datagen
    scenes: [train]
    samples: 8000
    rounds: 1
    network: train_union_extra2
    encoder: pretrain
    workers: 2
    camera: [ideal, aideck-mono-half, aideck-color-half]
    seed: 4
  - name: datagen_iteration_extra
    kind: datagen
    scenes: [scenes_extra, scenes_extra2]
    samples: 1000
    rounds: 1
    network: train_union_extra2
    encoder: pretrain
    workers: 2
    camera: [ideal, aideck-mono-half, aideck-color-half]
    seed: 5
  - name: train
    kind: train
    data: [datagen_train, datagen_extra, datagen_extra2, datagen_iteration, datagen_iteration_extra]
    encoder: pretrain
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
  - name: eval_learned_novel_mono_half
    kind: evaluate
    policy: learned
    model: train
    scenes: [novel]
    episodes: 200
    camera: aideck-mono-half
    seed: 0
  - name: eval_learned_novel_color_half
    kind: evaluate
    policy: learned
    model: train
    scenes: [novel]
    episodes: 200
    camera: aideck-color-half
    seed: 0
  - name: eval_learned_wild
    kind: evaluate
    policy: learned
    model: train
    scenes: [wild]
    episodes: 200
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
  - name: eval_expert_train
    kind: evaluate
    policy: expert
    scenes: [train]
    episodes: 200
    seed: 0
  - name: eval_expert_novel
    kind: evaluate
    policy: expert
    scenes: [novel]
    episodes: 200
    seed: 0
  - name: table1
    kind: table
    reports: [eval_expert_train, eval_learned_novel, eval_learned_train, eval_expert_novel]
