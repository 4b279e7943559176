"""The robots: one record per robot (``registry``): how its MJCF is built, its nominal and true
models, its drives' units, its default scenario and the plant keys it accepts."""
