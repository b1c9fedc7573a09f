"""Studies: an experiment at many points on the one engine (`engine`), made from a sweep
file (`sweep`), a robustness study (`robustness`); their files' typed schemas (`files`)."""
