"""Member statuses as stored in a results store's ``status`` variable (a light module: readers of a store need
these codes without importing the solver).

* pending (0): not computed yet;
* done (1): a result that passed every health check of the run (:mod:`solver.health`);
* failed (2): no result, for a reason outside the member's physics (an exception, its worker died each time, the
  wall-time limit);
* invalid (3): the member's parameters make no model (``phi_bed > phi_int``, a release off the grid): the reason
  names the field;
* unstable (4): the run failed a health check: the reason names the check, the step, the time and the cell.

Every status but done carries its reason in the store.
"""

STATUS_PENDING, STATUS_DONE, STATUS_FAILED, STATUS_INVALID, STATUS_UNSTABLE = 0, 1, 2, 3, 4
STATUS_MEANINGS = "pending done failed invalid unstable"
STATUS_NAMES = STATUS_MEANINGS.split()          # by code
STATUS_CODES = list(range(len(STATUS_NAMES)))
