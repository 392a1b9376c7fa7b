"""How a flight is integrated: the fixed-step RK4 ``lax.scan`` and its batches.

Step control and extrema (``integrator``), the location of the model's events (``events``),
``fly``/``fly_jit``/``fly_batch``/``fly_history`` and the error estimate (``flight``), the batch
dispatch over devices (``dispatch``), CPU device setup (``cpu``) and the persistent compilation
cache (``cache``).

May import: ``rocketjax.model``, ``rocketjax.core``.
"""
