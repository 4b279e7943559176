"""The model in independent coordinates, eqs. (1)-(6): what a model offers (``protocol``),
Sliding Star's closed form (``closed_form``, ``kinematics``, compiled in ``_kernels.c``), the model of
any closed-loop MJCF (``mjcf_model`` with ``closure`` and ``terms``, compiled in ``_mjcf_kernels.c``
through ``mjcf_compiled``) and the CasADi form of the closed form (``casadi_model``)."""
