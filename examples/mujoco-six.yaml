# The six MuJoCo tasks of the seed (Chapters 5-6), in the order of Table 5.1.
name: mujoco-six
method: simknot
budget: cpu
seeds: [0, 1, 2]
knowledge_base: null
baseline: true
tasks:
  - {name: ip-dense, env_id: InvertedPendulum-v5, reward: dense}
  - {name: idp, env_id: InvertedDoublePendulum-v5}
  - {name: hopper, env_id: Hopper-v5}
  - {name: walker2d, env_id: Walker2d-v5}
  - {name: halfcheetah, env_id: HalfCheetah-v5}
  - {name: swimmer, env_id: Swimmer-v5}
