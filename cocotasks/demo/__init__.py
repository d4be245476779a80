"""The generated demo world: scenes, hidden preferences, simulated annotators and detector.

``world`` writes it (``cocotasks demo-world``); ``simulated_annotators`` (``Annotator``, panels,
votes), ``world_panel`` (a panel able to vote on any image of a world), ``quality_trial`` and the
campaign queue it simulates vote by vote, ``queue_simulation``. The
pipeline that runs every stage on it is :mod:`cocotasks.pipeline.demo`.
"""
