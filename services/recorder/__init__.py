"""Record every stream of the pipeline into MCAP, replay it in place of any stage, export it.

See docs/recording.md: ``kagami record``, ``kagami up --record``, ``kagami replay``,
``kagami up --source mcap:FILE``, ``kagami export``, ``kagami bench record``.
"""
