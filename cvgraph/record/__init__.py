"""Recording datasets from a simulator: ``cvgraph record airsim`` drives the
official AirSim client through a route and writes the project's dataset
format as it goes (``airsim``), with the frame conventions in ``frames`` and
a stand-in server that renders synthcity for trying it without a simulator
(``stand_in``)."""
