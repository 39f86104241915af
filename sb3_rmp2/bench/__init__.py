"""Benchmark scripts: they print tables and write plots; no test asserts on their timings.

- ``python -m sb3_rmp2.bench``: solver latency, gradients, scaling, PPO throughput, and the parts below.
- ``python -m sb3_rmp2.bench.training_speed``: PPO and NPG with default settings, RMP2Policy vs MlpPolicy.
- ``python -m sb3_rmp2.bench.first_call``: first iteration and first compiled call, cold and warm caches.
- ``python -m sb3_rmp2.bench.official_tf``: the paper's TensorFlow RMP² beside this solver.
- ``python -m sb3_rmp2.bench.panda_speed``: the Panda's solve beside the paper's TensorFlow franka graph.
- ``python -m sb3_rmp2.bench.vec_env``: the native vector env against DummyVecEnv.
- ``python -m sb3_rmp2.bench.pendulum``: NPG beside TRPO on Pendulum-v1.
"""
