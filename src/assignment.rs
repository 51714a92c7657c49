//! Linear assignment: Jonker-Volgenant with a cost limit (the semantics of `lap.lapjv(extend_cost=True, cost_limit=..)`) and greedy matching.
