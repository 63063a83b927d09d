"""Tuning a user controller's declared gains (``tune --engine drake``).

A user controller (``"package.module:factory"``, :mod:`aerialftc.controllers.user`) declares its
tunable gains with bounds (:func:`aerialftc.controllers.user.tunable`); the decision vector is
those gains in declaration order, each within its bounds, and each evaluation flies the Drake
diagram with them as the scenario's ``[controller.gains]``. The objectives, DoFs, seeds and the
evaluation are :class:`aerialftc.tuning.problem.GainTuningProblem`'s.
"""

from __future__ import annotations

import numpy as np
from pymoo.core.problem import ElementwiseProblem

from aerialftc.controllers.user import declared_gains, user_gains
from aerialftc.tuning.problem import GainTuningProblem, tuning_settings


class UserGainTuningProblem(GainTuningProblem):
    """The declared gains of user controller ``controller`` on ``scenario`` as a pymoo problem.

    Parameters
    ----------
    scenario : Scenario or str
    controller : str
        ``"package.module:factory"``; default the scenario's.
    objectives, dofs : sequence of str, optional
        As :class:`~aerialftc.tuning.problem.GainTuningProblem`.
    """

    def __init__(self, scenario, controller=None, *, objectives=None, dofs=None, **kwargs):
        scenario, objectives, dof_names, seeds = tuning_settings(scenario, objectives, dofs)
        controller = str(controller or scenario.controller)
        declared = declared_gains(controller)
        if not declared:
            raise ValueError(f"controller {controller!r} declares no tunable gains (see "
                             "aerialftc.controllers.user.tunable)")  # fmt: skip
        names = list(declared)
        xl = np.array([declared[k].lo for k in names])
        xu = np.array([declared[k].hi for k in names])
        n_obj = len(objectives) * len(dof_names)
        ElementwiseProblem.__init__(self, n_var=len(names), n_obj=n_obj, n_ieq_constr=1, xl=xl,
                                    xu=xu, **kwargs)  # fmt: skip
        own = scenario.gains if controller == scenario.controller else {}
        start = user_gains(controller, own, scenario.vehicle.name)
        self._x0 = np.array([start[k] for k in names])
        self._four_dof = False
        self._keep(scenario, controller, objectives, dof_names, seeds, names, None)

    @property
    def nominal(self) -> np.ndarray:
        """The scenario's gains (or the declared defaults) as a decision vector."""
        return self._x0.copy()

    def full_vector(self, x) -> np.ndarray:
        return np.asarray(x, dtype=float)

    def gains(self, x) -> dict:
        """The gains mapping of a decision vector (the factory's ``gains``)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_var,):
            raise ValueError(f"decision vector must have {self.n_var} entries, got {x.shape}")
        return {k: float(v) for k, v in zip(self.var_labels, x, strict=True)}

    def scenario_for(self, x):
        """The scenario flown for ``x``: the controller with these ``[controller.gains]``."""
        return self.scenario.replace(controller=self.controller, gains=self.gains(x),
                                     gains_preset="")  # fmt: skip


def tuning_problem(scenario, controller=None):
    """The Drake tuning problem of ``controller`` on ``scenario``: a user controller's declared
    gains, else the registry's (:class:`~aerialftc.tuning.problem.GainTuningProblem`)."""
    from aerialftc.controllers.user import is_user_controller

    if is_user_controller(controller or scenario.controller):
        return UserGainTuningProblem(scenario, controller)
    return GainTuningProblem(scenario, controller)


def gains_mapping(scenario) -> dict:
    """The gains ``scenario`` resolves to, as a mapping: a user controller's declared gains
    with the scenario's over them, else the gains dataclass's fields."""
    from aerialftc.controllers.user import is_user_controller
    from aerialftc.scenario import resolve_gains

    if is_user_controller(scenario.controller):
        return user_gains(scenario.controller, scenario.gains, scenario.vehicle.name)
    return resolve_gains(scenario).as_dict()


__all__ = ["UserGainTuningProblem", "gains_mapping", "tuning_problem"]
