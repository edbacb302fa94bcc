"""meshcat 0.3 and Pinocchio's meshcat visualizer, imported without meshcat's warning.

meshcat 0.3 imports pyzmq's deprecated ``zmq.eventloop.ioloop``; the viewer's modules take
meshcat from here, so that the warning is silenced in one place.
"""

import warnings

with warnings.catch_warnings():  # meshcat 0.3 imports the deprecated zmq.eventloop.ioloop
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation
    from pinocchio.visualize import MeshcatVisualizer

__all__ = ["Animation", "MeshcatVisualizer", "meshcat", "mg"]
