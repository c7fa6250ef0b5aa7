# Table 6.2, sequence B (seed Chapter 6). In the seed, SimKnoT chose HalfCheetah → Hopper,
# Hopper → IP, HalfCheetah → Swimmer, HalfCheetah → IDP (which hurt, Fig. 6.2) and
# Hopper → Walker2D.
name: table-6.2-sequence-b
method: simknot
budget: cpu
seeds: [0, 1, 2]
knowledge_base: null
baseline: true
tasks:
  - {name: halfcheetah, env_id: HalfCheetah-v5}
  - {name: hopper, env_id: Hopper-v5}
  - {name: ip-dense, env_id: InvertedPendulum-v5, reward: dense}
  - {name: swimmer, env_id: Swimmer-v5}
  - {name: idp, env_id: InvertedDoublePendulum-v5}
  - {name: walker2d, env_id: Walker2d-v5}
