"""``hydra/sweeper=optuna_study`` under the name Hydra requires of a sweeper (a class of the
``hydra_plugins`` namespace); the sweeper is :class:`dribble.optuna_sweeper.StudySweeper`."""
from dribble.optuna_sweeper import StudySweeper


class OptunaStudySweeper(StudySweeper):
    """Trials asked of an Optuna study, launched as dribble jobs, told back (:mod:`dribble.optuna_sweeper`)."""
