"""Forward model of a two-car collision: scenario files, tyres, impulses, the pymunk world.

Data flows one way: a :class:`~sim.scenario.Scenario` goes into :func:`~sim.world.simulate`,
which returns a :class:`~sim.trajectory.Trajectory`. Nothing here knows about the search or the
renderer.
"""
