"""kagami.pose_synthesiser: the spring-and-gravity skeleton of paper §2.2 (docs/design.md §1.3).

- :mod:`.skeleton`: config/skeleton.yaml as index arrays, scaling, the user's height estimate;
- :mod:`.relax`: the relaxation (equations 1 and 2) with its constraints, and the final projection
  (beyond the paper, switchable: the swivel model's elbows, shoulders turned toward far hands);
- :mod:`.synthesis`: one frame: points -> pins (head from the face, holds, reach) -> relax -> body;
- :mod:`.fitting`: a translation and a quaternion per link, with a consistent twist;
- :mod:`.postures`: the afforded finger postures;
- :mod:`.swivel`: the elbow's swivel-angle model (beyond the paper; config/skeleton.yaml ``synthesis``);
- :mod:`.fabrik`: the FABRIK baseline; :mod:`.bench` (``kagami bench pose``), :mod:`.bench_motion`
  (``--motion``: captured clips, paper vs ours vs FABRIK) and :mod:`.plots`;
- :mod:`.service`: the process shell (``targets`` / ``effectors`` in, ``skeleton`` out).
"""
