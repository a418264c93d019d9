# Budgets of the imitation baselines (agents.imitation), per scenario id.
HJCar-v0: &hjcar
  bc: {n_episodes: 50, epochs: 30}
  dagger: {rounds: 4, episodes_per_round: 15, epochs: 15}
HJCarFree-v0: *hjcar
HJCarParallelParking-v0: *hjcar
HJCarNarrowSpot-v0: *hjcar
