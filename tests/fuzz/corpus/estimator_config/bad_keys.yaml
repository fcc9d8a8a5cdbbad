solver:
  time_budget_s: -1
  bogus: 3
