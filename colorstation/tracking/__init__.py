"""Live and replayed tracking: DTrack2 ASCII over UDP, trajectories, body → projector.

- :mod:`.dtrack`: pure parser of DTrack2 ASCII datagrams.
- :mod:`.receiver`: UDP receiver (frame ordering, latest pose per body, tracking lost).
- :mod:`.replay`: trajectory JSON Lines and a DTrack2 UDP sender for tests and benchmarks.
- :mod:`.mapping`: tracked body → projector pose (eq. 2, mm → scene units).
"""
