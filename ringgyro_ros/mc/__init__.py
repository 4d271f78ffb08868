"""Monte Carlo over manufactured gyros (``ringgyro_mc``): many sensors, each as configured with drawn
parameters and its own noise seed, run in batches of one :class:`ringgyro_ros.physics.batch.RingBatch`
each on Dask distributed.

- :mod:`.spec`      SPEC.yaml: validation, the distributions, the spec's identity (hash)
- :mod:`.draws`     realisations: seeds (``SeedSequence(seed).spawn``) and drawn values
- :mod:`.workload`  what the sensors run over: a profile for a duration, or recordings (bags)
- :mod:`.simulate`  one worker task: a batch of realisations as one RingBatch over one workload item
- :mod:`.metrics`   per realisation and axis: bias, scale factor, Allan deviation, errors, statuses
- :mod:`.store`     the results directory: one file per finished batch, resumable, the final CSV
- :mod:`.runner`    the Dask runner (a LocalCluster, or an existing scheduler by address)
- :mod:`.report`    summary.md (percentiles, rank correlations) and the figures
- :mod:`.outputs`   ``--keep-outputs``: each realisation's Imu stream as a rosbag2 (mcap)

No rclpy imports (recordings are read by :mod:`ringgyro_ros.bag`, which deserialises with it, only
for a bag workload). docs/montecarlo.md defines every metric and rule.
"""
