"""Learning datasets and dense trajectories made from recordings.

- ``resample``    the 500 Hz ticks sampled at fixed times (linear interpolation): one rule for
  both writers
- ``lerobot``     a LeRobot v3.0 dataset, one episode per recording (parquet, no cameras)
- ``trajectory``  the dense joint and base trajectory of one recording (CSV or parquet)

Its own layer above ``recording`` (it reads recordings, nothing reads it but the CLI), beside
``program``: neither needs the other.
"""
