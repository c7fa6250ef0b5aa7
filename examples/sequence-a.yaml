# Table 6.2, sequence A (seed Chapter 6): the six MuJoCo tasks in this order, from an empty
# knowledge base. In the seed, SimKnoT chose Swimmer → IDP, Swimmer → Walker2D, Walker2D →
# Hopper, Swimmer → IP and Swimmer → HalfCheetah (Swimmer → IDP hurt, Fig. 6.2).
name: table-6.2-sequence-a
method: simknot
budget: cpu                # `paper` is the seed's 950,000 steps per task
seeds: [0, 1, 2]
knowledge_base: null
baseline: true             # Eq. 6.1 needs the scratch learner on the same seeds
tasks:
  - {name: swimmer, env_id: Swimmer-v5}
  - {name: idp, env_id: InvertedDoublePendulum-v5}
  - {name: walker2d, env_id: Walker2d-v5}
  - {name: hopper, env_id: Hopper-v5}
  - {name: ip-dense, env_id: InvertedPendulum-v5, reward: dense}
  - {name: halfcheetah, env_id: HalfCheetah-v5}
