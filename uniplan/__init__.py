"""The tools around the library: the ``uniplan`` command, batch studies, suites, the demo,
file export, plots, and a loopback server for tests, benchmarks and examples.

They may import both other layers, the library (:mod:`planner`) and the service and its
client (:mod:`api`); neither imports them. Each tool's third-party packages come with an
extra (``plot``, ``batch``, ``service``, ``client``) and are imported only where needed.
"""
