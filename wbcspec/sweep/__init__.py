"""Sweeps: many runs of one behavior file with some of its values varied.

A sweep file (`schema`) names a behavior file and the values to vary in it; `design` turns it into
points (one behavior mapping each) and checks every varied path against the behavior schema before
anything runs; `engines` runs the points on local worker processes or a Ray cluster; `results`
keeps every finished point (so Ctrl-C and `--resume` lose nothing) and writes the table; `plot`
draws it.
"""
