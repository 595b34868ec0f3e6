"""Parametric studies (`rths study`): a plan of points over configuration keys (plan.py),
the mooring line regenerated for a water depth or a line material (tether.py), one engine
run per point turned into one table row (point.py), the points run on Dask or serially with
resume (runner.py), and the figures of the table (plots.py)."""
