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

#: Found by the long fuzzing run: nine followers with a 0.9 m GPS, the leader at 95 % of their top
#: speed; follower_5's heading estimate goes half a turn wrong, and steering by it (the estimated
#: bearing to its predecessor's broadcast) it turns round and drives into follower_6 (0.42 m). The
#: camera's bearing, relative to the true heading, turns it the right way.
HALF_A_TURN_OFF = {
    "simulation": {"dt": 0.1, "duration": 34.2, "map_size": 40.0, "seed": 28235293},
    "leader": {"path": "lane_change", "speed": 1.1710361072504625, "laps": 1},
    "followers": {"count": 9, "desired_distance": 1.5795548482660973, "max_speed": 1.2339388310812889,
                  "safe_distance": "auto", "gps": True},
    "sensors": {"camera_range_std": 0.06825300888883463, "camera_bearing_std": 0.018599957536450832,
                "gps_noise_std": 0.907071623519677, "encoder_noise_std": 0.048456944701259434,
                "comm_drop_probability": 0.0, "gps_outage_probability": 0.005751360895370451},
    "faults": [
        {"kind": "comm_loss", "robot": "follower_1", "start": 29.236715965470413, "end": 64.84715305180653},
        {"kind": "camera_loss", "robot": "follower_7", "start": 11.101175122100603,
         "end": 21.941872107429298},
    ],
}

#: Found by the long fuzzing run: a camera 80 times more precise than the GPS (0.01 m against 0.8 m),
#: and eight followers 4.5 m apart in a line behind the circle's start, the last ones up to 16 m off
#: the map, where the GPS clamps every fix to x = 0 (Eq. 33). Fusing those fixes whole, the filters'
#: GPS and camera re-seeds fought (``gps_reseeded`` and ``camera_reseeded`` every half second) and the
#: heading estimates went astray; follower_5, its predecessor out of camera range (32 m), steered by its
#: estimate, faced backwards and drove into follower_6 (2.51 m, safe 2.96 m). HEADING_ASTRAY and
#: HALF_A_TURN_OFF start off the map too. Fixed by ``sensors.gps_fix_to_fuse``.
RESEEDS_FIGHT = {
    "simulation": {"dt": 0.1, "duration": 111.4, "map_size": 40.0, "seed": 1879293},
    "leader": {"path": "circle", "speed": 0.5696405151445273, "laps": 1},
    "followers": {"count": 8, "desired_distance": 4.495119953603442, "max_speed": 0.7568756436755104,
                  "safe_distance": 2.960448764256794, "gps": True},
    "sensors": {"camera_range_std": 0.01, "camera_bearing_std": 0.027604962939502264,
                "gps_noise_std": 0.79647579100631, "encoder_noise_std": 0.1,
                "comm_drop_probability": 0.06811004883915023, "gps_outage_probability": 0.012042188810730055},
    "faults": [
        {"kind": "gps_outage", "robot": "leader", "start": 6.789526029047931, "end": 33.64519887121421},
        {"kind": "camera_loss", "robot": "follower_8", "start": 0.0, "end": 14.204330045795617},
        {"kind": "comm_loss", "robot": "follower_7", "start": 37.8479178832339, "end": 54.57223624119125},
        {"kind": "camera_loss", "robot": "follower_7", "start": 50.62042212378659, "end": 61.170705747927876},
        {"kind": "comm_loss", "robot": "follower_8", "start": 35.99020510003708, "end": 39.16304903708082},
        {"kind": "gps_outage", "robot": "follower_5", "start": 76.16730752110725, "end": 84.79652206616814},
    ],
}

#: Found by the long fuzzing run: a 30 m figure eight, four followers 3.4 m apart without GPS. At the
#: crossing follower_4 stands (its predecessor, follower_3, comes round towards it); follower_3 loses
#: its radio at 92.2 s, steers after follower_2 by camera, and no longer hears follower_4, which it was
#: braking for, and which cannot reverse: it drove into it (0.35 m, safe 1.72 m). A robot that stood
#: in its last broadcast is now held where it stood while the radio is out (``sim.give_way``).
DEAF_AT_THE_CROSSING = {
    "simulation": {"dt": 0.1, "duration": 115.9, "map_size": 30.0, "seed": 0},
    "leader": {"path": "figure_eight", "speed": 0.40323678932096696, "laps": 1},
    "followers": {"count": 4, "desired_distance": 3.435787076999839, "max_speed": 0.7056712734660691,
                  "safe_distance": "auto", "gps": False},
    "sensors": {"camera_range_std": 0.01, "camera_bearing_std": 0.005235987755982988, "gps_noise_std": 0.2,
                "encoder_noise_std": 0.01, "comm_drop_probability": 0.0, "gps_outage_probability": 0.0},
    "faults": [{"kind": "comm_loss", "robot": "follower_1", "start": 0.0, "end": 43.835181554733495},
               {"kind": "comm_loss", "robot": "follower_3", "start": 92.20590465084167,
                "end": 140.47439489304838}],
}

#: Found by the long fuzzing run after the two fixes above: a 30 m figure eight driven lap after lap,
#: six followers without GPS, the leader at 95 % of their top speed. follower_6, deaf for its first
#: 44 s, comes back with its position estimate 0.4-0.7 m off (camera re-seeds); stepping aside at the
#: crowded crossing, it left follower_5's lane by its own broadcast but not in truth, and follower_5
#: drove on at 1.4 m/s to 1.12 m of it (safe 1.39 m, margin 0.22 m). The robot given way to must now
#: clear a lane ``sim.YIELD_CLEARANCE`` wider before the other drives on.
UNSEEN_WHILE_STEPPING_ASIDE = {
    "simulation": {"dt": 0.1, "duration": 86.0, "map_size": 30.0, "seed": 1090933},
    "leader": {"path": "figure_eight", "speed": 1.3268956352083956, "laps": "until_end"},
    "followers": {"count": 6, "desired_distance": 2.7839513157962217, "max_speed": 1.3967322475877848,
                  "safe_distance": "auto", "gps": False},
    "sensors": {"camera_range_std": 0.027558783984041768, "camera_bearing_std": 0.0188399489184357,
                "gps_noise_std": 0.2966778662846761, "encoder_noise_std": 0.0296612965302335,
                "comm_drop_probability": 0.0, "gps_outage_probability": 0.0},
    "faults": [{"kind": "comm_loss", "robot": "follower_1", "start": 39.04395754357128,
                "end": 67.81301902268876},
               {"kind": "comm_loss", "robot": "follower_1", "start": 0.0, "end": 23.11856009308313},
               {"kind": "comm_loss", "robot": "follower_6", "start": 0.0, "end": 44.091170252115475},
               {"kind": "comm_loss", "robot": "follower_2", "start": 7.255772031966212,
                "end": 43.087480022245835}],
}


#: Found by the long fuzzing run (session 10): six followers without GPS on a 30 m figure eight, 15 %
#: of messages dropped. follower_5 is deaf from the start (it hears no one, so it knows of no robot
#: but its predecessor, by camera) and its estimate is 1.5 m off (sigma 1.1 m); after a blind stop it
#: drives after its predecessor across the leader's lane. The leader gives way by follower_5's
#: broadcast, which puts it 1.5 m farther off, creeps on, and comes to 0.22 m of it. Giving way now
#: takes ``GAP_SIGMAS`` times both positions' uncertainty off the distance, as the safety layer does.
GIVEN_WAY_TO_AN_ESTIMATE = {
    "simulation": {"dt": 0.05, "duration": 38.85, "map_size": 30.0, "seed": 1367},
    "leader": {"path": "figure_eight", "speed": 1.2334875571572628, "laps": 1},
    "followers": {"count": 6, "desired_distance": 3.3933607220508244, "max_speed": 1.3799319268091486,
                  "safe_distance": "auto", "gps": False},
    "sensors": {"camera_range_std": 0.05, "camera_bearing_std": 0.052359877559829876,
                "gps_noise_std": 0.2073068658509387, "encoder_noise_std": 0.0597490569245934,
                "comm_drop_probability": 0.14761217845038396, "gps_outage_probability": 0.0},
    "faults": [{"kind": "comm_loss", "robot": "follower_2", "start": 0.0, "end": 38.31582523154838},
               {"kind": "comm_loss", "robot": "follower_5", "start": 0.0, "end": 33.8659342036615},
               {"kind": "camera_loss", "robot": "follower_5", "start": 0.0, "end": 0.5},
               {"kind": "camera_loss", "robot": "follower_5", "start": 12.346845300964418,
                "end": 19.237751017320406}],
}

#: Found by the long fuzzing run (session 10): three followers without GPS, follower_2 deaf for 30 s.
#: follower_3 stands (its gap is short of the desired one) as follower_2, steering after follower_1
#: by camera where the figure eight turns back, drives past it 1.28 m away (safe 1.70 m). follower_2
#: hears no one and cannot know; follower_3 cannot reverse. It now steps out of its predecessor's
#: lane when the camera puts it there (``sim.predecessor_coming``).
PASSED_BY_A_DEAF_PREDECESSOR = {
    "simulation": {"dt": 0.1, "duration": 38.9, "map_size": 30.0, "seed": 0},
    "leader": {"path": "figure_eight", "speed": 1.2334875571572628, "laps": 1},
    "followers": {"count": 3, "desired_distance": 3.3933607220508244, "max_speed": 1.3799319268091486,
                  "safe_distance": "auto", "gps": False},
    "sensors": {"camera_range_std": 0.0625, "camera_bearing_std": 0.017453292519943295, "gps_noise_std": 1.0,
                "encoder_noise_std": 0.0625, "comm_drop_probability": 0.0, "gps_outage_probability": 0.0},
    "faults": [{"kind": "comm_loss", "robot": "follower_1", "start": 0.0, "end": 22.0},
               {"kind": "comm_loss", "robot": "follower_2", "start": 0.0, "end": 30.0},
               {"kind": "camera_loss", "robot": "follower_2", "start": 0.0, "end": 1.0},
               {"kind": "camera_loss", "robot": "follower_1", "start": 0.0, "end": 3.0}],
}

#: Found by the long fuzzing run (session 10): three followers without GPS on a circle; follower_3's
#: camera is out for its first 63 s, so it knows where it is only by dead reckoning from its start,
#: which happened to be 2.0 m off (sigma 0.71 m: a 2.8 sigma draw, Eq. 1's initial spread). Keeping
#: its estimated gap short by two sigma, it drove to 0.44 m behind follower_2 (safe 0.75 m); with
#: three (``sim.GAP_SIGMAS``) it keeps 1.3 m.
BLIND_FROM_A_BAD_START = {
    "simulation": {"dt": 0.1, "duration": 71.5, "map_size": 30.0, "seed": 2079891},
    "leader": {"path": "circle", "speed": 0.45, "laps": 1},
    "followers": {"count": 3, "desired_distance": 1.5, "max_speed": 1.5, "safe_distance": "auto",
                  "gps": False},
    "sensors": {"camera_range_std": 0.03125, "camera_bearing_std": 0.017453292519943295, "gps_noise_std": 1.0,
                "encoder_noise_std": 0.015625, "comm_drop_probability": 0.0, "gps_outage_probability": 0.0},
    "faults": [{"kind": "camera_loss", "robot": "follower_3", "start": 43.992156009980576,
                "end": 63.405667169799216},
               {"kind": "comm_loss", "robot": "follower_3", "start": 0.0, "end": 1.5},
               {"kind": "camera_loss", "robot": "follower_3", "start": 0.0, "end": 45.60127582554696}],
}

#: Found by the long fuzzing run at the end of session 10: five followers without GPS on a 40 m
#: figure eight, the leader as fast as they are. follower_3 and follower_4 both lose their radios
#: (38.4 s and 41.7 s). follower_3, steering after follower_2 by camera where the path turns back,
#: drives past follower_4, which stands, 1.68 m away (safe 2.33 m, margin 0.32 m): follower_4 had
#: begun to step out of its lane by follower_3's broadcast heading, and stopped when that went stale.
#: Fixed by the camera's own track of the predecessor (``sim.track_predecessor``), which gives the
#: lane's heading without a broadcast: follower_4 steps aside, and the gap stays above 2.5 m.
BOTH_DEAF_AT_THE_TURN = {
    "simulation": {"dt": 0.1, "duration": 62.3, "map_size": 40.0, "seed": 0},
    "leader": {"path": "figure_eight", "speed": 1.4633729232814559, "laps": 1},
    "followers": {"count": 5, "desired_distance": 4.653220149390451, "max_speed": 1.4633729232814559,
                  "safe_distance": "auto", "gps": False},
    "sensors": {"camera_range_std": 0.05920434913421416, "camera_bearing_std": 0.008726646259971648,
                "gps_noise_std": 0.9992759621427432, "encoder_noise_std": 0.0732951959586323,
                "comm_drop_probability": 0.0, "gps_outage_probability": 0.0},
    "faults": [{"kind": "comm_loss", "robot": "follower_3", "start": 38.44081142118945,
                "end": 64.3594506023259},
               {"kind": "comm_loss", "robot": "follower_1", "start": 57.335196524271524,
                "end": 78.82680344092229},
               {"kind": "comm_loss", "robot": "follower_4", "start": 41.748853304549385,
                "end": 58.50639123921462}],
}

#: Found in session 11 by perturbing ``BOTH_DEAF_AT_THE_TURN`` (camera noise, seeds, fault times; 4 of
#: 60 variants failed): follower_4 loses its radio at 37.5 s, when it last hears follower_5 stepping
#: aside at 0.3 m/s; follower_5 stops 0.1 s later. Where the figure eight turns back follower_4 steers
#: after follower_3 by camera, straight at follower_5, which it took to have moved on: follower_5 steps
#: aside at 0.3 m/s from a predecessor coming at 1.4 m/s and is passed at 1.13 m (safe 2.26 m). A deaf
#: robot now holds its own follower where it last heard it (``sim.stays_put``), and waits.
DEAF_BACK_AT_ITS_FOLLOWER = {
    "simulation": {"dt": 0.1, "duration": 62.3, "map_size": 40.0, "seed": 904496091},
    "leader": {"path": "figure_eight", "speed": 1.4633729232814559, "laps": 1},
    "followers": {"count": 5, "desired_distance": 4.526257065088107, "max_speed": 1.4633729232814559,
                  "safe_distance": "auto", "gps": False},
    "sensors": {"camera_range_std": 0.04076152515461017, "camera_bearing_std": 0.030855799452055015,
                "gps_noise_std": 0.9992759621427432, "encoder_noise_std": 0.0732951959586323,
                "comm_drop_probability": 0.0, "gps_outage_probability": 0.0},
    "faults": [{"kind": "comm_loss", "robot": "follower_3", "start": 35.40378027233699,
                "end": 69.32086250351217},
               {"kind": "comm_loss", "robot": "follower_1", "start": 54.767351167334795,
                "end": 76.39547811319332},
               {"kind": "comm_loss", "robot": "follower_4", "start": 37.480754028459046,
                "end": 56.084422429181984}],
}

#: Found in session 11 by perturbing ``UNSEEN_WHILE_STEPPING_ASIDE`` (2 of 40 variants failed): a
#: 30 m figure eight, six followers without GPS. follower_6 is deaf for 47 s and its estimate drifts
#: 2.3 m from the truth (sigma 1.1 m); follower_2, deaf from 8.9 s to 43 s, holds it where its last
#: heard broadcast put it, gives way to it for 13 s, and drives on when that point leaves its lane,
#: straight into follower_6 (0.15 m). The lane is now wider by the ``GAP_SIGMAS`` sigma of both
#: positions, as the distance is shorter by it.
HELD_WHERE_IT_SEEMED = {
    "simulation": {"dt": 0.1, "duration": 86.0, "map_size": 30.0, "seed": 437154186},
    "leader": {"path": "figure_eight", "speed": 1.3268956352083956, "laps": "until_end"},
    "followers": {"count": 6, "desired_distance": 2.9557811974740953, "max_speed": 1.3967322475877848,
                  "safe_distance": "auto", "gps": False},
    "sensors": {"camera_range_std": 0.061395390369335445, "camera_bearing_std": 0.03221420548891513,
                "gps_noise_std": 0.2966778662846761, "encoder_noise_std": 0.0296612965302335,
                "comm_drop_probability": 0.0, "gps_outage_probability": 0.0},
    "faults": [{"kind": "comm_loss", "robot": "follower_1", "start": 36.860541458181814,
                "end": 70.1588929775264},
               {"kind": "comm_loss", "robot": "follower_1", "start": 4.922768994784345,
                "end": 24.075245776945195},
               {"kind": "comm_loss", "robot": "follower_6", "start": 0.0, "end": 47.17172971052695},
               {"kind": "comm_loss", "robot": "follower_2", "start": 8.923696512384058,
                "end": 42.98564252458185}],
}

#: Found in session 11 by perturbing ``BOTH_DEAF_AT_THE_TURN`` (1 of 50 variants on the final code), held
#: since session 12 by the camera's view of every robot: follower_3 loses its radio at 41.2 s, 16 m behind its
#: predecessor, and waits 17.6 s for follower_5, held where it stood. When follower_5 falls behind its
#: line (follower_3 turns on the spot, steering by its camera), it drives on at 1.46 m/s to catch up,
#: across the figure eight's centre, as the leader comes round to it. The leader hears it, brakes and
#: stops 3.5 m before it; follower_3, deaf, knows nothing of a leader that was moving when it last
#: heard it, and a camera that saw only its predecessor let it drive into the leader (0.12 m). Now its
#: camera sees the leader in its way, and it brakes.
LEADER_UNHEARD_AT_THE_CROSSING = {
    "simulation": {"dt": 0.1, "duration": 62.3, "map_size": 40.0, "seed": 905266064},
    "leader": {"path": "figure_eight", "speed": 1.4633729232814559, "laps": 1},
    "followers": {"count": 5, "desired_distance": 4.536420601305685, "max_speed": 1.4633729232814559,
                  "safe_distance": "auto", "gps": False},
    "sensors": {"camera_range_std": 0.03581354881787999, "camera_bearing_std": 0.03365867471440691,
                "gps_noise_std": 0.9992759621427432, "encoder_noise_std": 0.0732951959586323,
                "comm_drop_probability": 0.0, "gps_outage_probability": 0.0},
    "faults": [{"kind": "comm_loss", "robot": "follower_3", "start": 41.21615225039124,
                "end": 66.52019689836155},
               {"kind": "comm_loss", "robot": "follower_1", "start": 61.4889977291766,
                "end": 82.43073993275114},
               {"kind": "comm_loss", "robot": "follower_4", "start": 45.93122959503701,
                "end": 53.77226858389059}],
}

#: Found by the long fuzzing run on the final code of session 11 (after 1313 passing examples), held since
#: session 12 as that one: the same kind as ``LEADER_UNHEARD_AT_THE_CROSSING``, between two followers, and
#: failing on the session's first code too (0.12 m). Ten followers with GPS on a 50 m figure eight;
#: follower_6 is deaf for 59 s and blind for its first 37 s, so it stands while its convoy drives on.
#: When its camera is back it catches up at 1.23 m/s, steering straight at follower_5 far ahead, and
#: meets follower_1 coming the other way round the figure eight; follower_1 hears it and stops,
#: follower_6 could not know and drove into it (0.057 m).
CATCHING_UP_DEAF = {
    "simulation": {"dt": 0.1, "duration": 90.4, "map_size": 50.0, "seed": 0},
    "leader": {"path": "figure_eight", "speed": 0.9486107405131916, "laps": 1},
    "followers": {"count": 10, "desired_distance": 1.8309098150556302, "max_speed": 1.2256427073879816,
                  "safe_distance": "auto", "gps": True},
    "sensors": {"camera_range_std": 0.01, "camera_bearing_std": 0.017453292519943295, "gps_noise_std": 0.2,
                "encoder_noise_std": 0.01, "comm_drop_probability": 0.0, "gps_outage_probability": 0.0},
    "faults": [{"kind": "comm_loss", "robot": "follower_6", "start": 0.0, "end": 59.0},
               {"kind": "camera_loss", "robot": "follower_6", "start": 0.0, "end": 37.222105339251186}],
}
