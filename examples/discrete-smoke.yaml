# Chapter 4 in one small sequence: discrete and discretised tasks, Q-learning with the seed's
# schedules, the value-based similarity (mean of I^S chooses the source) and Q transfer.
# A knowledge base may hold both kinds; each target is compared with entries of its own kind.
name: discrete-smoke
method: simknot           # continuous tasks only; discrete tasks always use Chapter 4's method
budget: smoke             # discrete tasks: 400 episodes (`cpu`: 30,000; `paper`: 300,000)
seeds: [0, 1]
knowledge_base: null
baseline: true            # Q-learning from scratch on the same seeds, for Eq. 6.1
discrete_similarity: state
tasks:
  - {name: frozenlake, env_id: FrozenLake-v1, env_kwargs: {is_slippery: false}}
  - {name: mountaincar, env_id: MountainCar-v0, discretize: seed}
  - {name: frozenlake-8x8, env_id: FrozenLake-v1, env_kwargs: {map_name: 8x8, is_slippery: false}}
  - {name: frozenlake-again, env_id: FrozenLake-v1, env_kwargs: {is_slippery: false}}
