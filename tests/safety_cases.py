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

#: Found by the long fuzzing run: follower_4, with no GPS, inherits its predecessor's 1 m error
#: through the camera; follower_2's link comes back at 78.3 s and corrects follower_3 at once,
#: while follower_4's camera is out (77.7-87.2 s). follower_4's own estimate is still 1 m off, the
#: estimated gap says 2.7 m where it is 1.5 m, and a follower that trusts it drives to 0.4 m.
CORRECTED_WHILE_BLIND = {
    "simulation": {"dt": 0.1, "duration": 101.2, "map_size": 50.0, "seed": 107},
    "leader": {"path": "circle", "speed": 0.25, "laps": 1},
    "followers": {"count": 4, "desired_distance": 1.5, "max_speed": 0.5, "safe_distance": 1.0, "gps": False},
    "sensors": {"camera_range_std": 0.09, "camera_bearing_std": 0.018, "gps_noise_std": 0.71,
                "encoder_noise_std": 0.086, "comm_drop_probability": 0.0, "gps_outage_probability": 0.0},
    "faults": [{"kind": "comm_loss", "robot": "follower_1", "start": 0.0, "end": 57.6},
               {"kind": "camera_loss", "robot": "follower_1", "start": 0.0, "end": 20.1},
               {"kind": "comm_loss", "robot": "follower_2", "start": 57.3, "end": 78.3},
               {"kind": "camera_loss", "robot": "follower_4", "start": 77.7, "end": 87.2}],
}

#: Found by the long fuzzing run: follower_6 and follower_7 re-seed from GPS and camera by turns
#: (a camera 0.01 m precise against a 0.3 m GPS), their estimated headings a radian off; steering by
#: them, follower_7 swings round towards follower_6. A safety layer that took the bearing from the
#: estimate thought it was driving square to its predecessor and let it close to 0.77 m; the
#: camera's bearing says where the predecessor really is.
HEADING_ASTRAY = {
    "simulation": {"dt": 0.1, "duration": 45.0, "map_size": 50.0, "seed": 6},
    "leader": {"path": "straight", "speed": 0.3438479684898573, "laps": 1},
    "followers": {"count": 7, "desired_distance": 1.8005102284315992, "max_speed": 0.6876959369797147,
                  "safe_distance": "auto", "gps": True},
    "sensors": {"camera_range_std": 0.01, "camera_bearing_std": 0.017133943168600188,
                "gps_noise_std": 0.3044085159586468, "encoder_noise_std": 0.08818423741151105,
                "comm_drop_probability": 0.0, "gps_outage_probability": 0.0},
    "faults": [{"kind": "camera_loss", "robot": "follower_3", "start": 1e-09, "end": 19.124940651034237},
               {"kind": "comm_loss", "robot": "follower_5", "start": 0.0, "end": 6.115358684754791},
               {"kind": "comm_loss", "robot": "follower_4", "start": 18.513224837196844,
                "end": 67.37498951037051},
               {"kind": "camera_loss", "robot": "follower_4", "start": 37.91847926541497,
                "end": 39.91847926541497},
               {"kind": "camera_loss", "robot": "follower_5", "start": 0.0, "end": 2.782778022211085}],
}
