"""How each robot's MJCF is built: the shipped Sliding Star file with its perturbations
(``sliding_star_mjcf``), the generated robots (``generators``) and their perturbations
(``robot_perturbation``). Imports only ``sliding_star.errors`` and the MJCF data."""
