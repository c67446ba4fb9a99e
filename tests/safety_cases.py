"""Scenarios where robots other than a follower's predecessor come into its way (``sim.give_way``).

Shared by ``tests/test_safety.py`` (the gaps are kept), ``tests/test_montecarlo.py`` (a batch runs
them as single runs do) and ``tests/test_system.py`` (the engine runs them as the reference does).
"""

#: Default scenario, three followers, follower_1 blind and deaf for the first 30 s: it stands while
#: the leader drives round the right lobe; when it hears again, the leader is coming back at it.
LONG_BLIND_STOP = {
    "followers": {"count": 3},
    "faults": [{"kind": "comm_loss", "robot": "follower_1", "start": 0.0, "end": 30.0},
               {"kind": "camera_loss", "robot": "follower_1", "start": 0.0, "end": 30.0}],
}
#: A 30 m map, the leader as fast as its followers (no headroom to close up), seven followers 2 m
#: apart, follower_1 blind and deaf for the first 12 s: the convoy stretches to half a lap, and the
#: leader, round the lobe, comes to the centre as the convoy goes through it.
STRETCHED_AT_THE_CROSSING = {
    "simulation": {"map_size": 30.0, "duration": 30.0},
    "leader": {"speed": 1.5},
    "followers": {"count": 7, "desired_distance": 2.0, "max_speed": 1.5},
    "sensors": {"camera_min_range": 0.2},
    "faults": [{"kind": "comm_loss", "robot": "follower_1", "start": 0.0, "end": 12.0},
               {"kind": "camera_loss", "robot": "follower_1", "start": 0.0, "end": 12.0}],
}

#: The crossing, shorter: the leader gives way, followers step aside, all within 24 s.
CROSSING = {**STRETCHED_AT_THE_CROSSING, "simulation": {"map_size": 30.0, "duration": 24.0}}
