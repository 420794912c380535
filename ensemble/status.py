"""Member statuses as stored in a results store's ``status`` variable (a light module: readers of a store need
these codes without importing the solver)."""

STATUS_PENDING, STATUS_DONE, STATUS_FAILED = 0, 1, 2
STATUS_MEANINGS = "pending done failed"
