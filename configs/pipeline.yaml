# The recipe of the shipped model (perception/models/learned.pt) and its Table 1, for
# `python -m tools.pipeline --out runs/NAME` (format: tools/pipeline_recipe.py and the
# README's "The learning pipeline in one command"). It gives the commands of
# perception/models/pipeline.json, each stage's outputs under runs/NAME/STAGE/: the
# encoder pretrained here is the one the data runs and trainings use, and the
# evaluations fly the model trained here. Stage names follow pipeline.json's stages_s.
version: 1
stages:
  - name: pretrain
    kind: pretrain
    scenes: [train]
    views: 4000
    epochs: 8
    seed: 0
  - name: datagen_train
    kind: datagen
    scenes: [train]
    samples: 16000
    encoder: pretrain
    workers: 2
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
    seed: 1
  - name: datagen_extra2
    kind: datagen
    scenes: [scenes_extra2]
    samples: 4000
    encoder: pretrain
    workers: 2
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
    seed: 4
  - name: datagen_iteration_extra
    kind: datagen
    scenes: [scenes_extra, scenes_extra2]
    samples: 1000
    rounds: 1
    network: train_union_extra2
    encoder: pretrain
    workers: 2
    seed: 5
  - name: train
    kind: train
    data:
      - datagen_train
      - datagen_extra
      - datagen_extra2
      - datagen_iteration
      - datagen_iteration_extra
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
    # in the order of pipeline.json's command (its shell glob's, then the last report)
    reports: [eval_expert_train, eval_learned_novel, eval_learned_train, eval_expert_novel]
