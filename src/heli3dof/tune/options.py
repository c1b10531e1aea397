"""The names a study's options take (imported by the command line without the engine)."""

OBJECTIVES = ("mean", "cvar90", "worst")
SAMPLERS = ("cmaes", "tpe")
STARTS = ("default", "center")
