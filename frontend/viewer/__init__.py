"""A Viser server that replays one stored evaluation in 3D: ``python -m frontend.viewer --results DIR``.

The backend starts one per opened replay as a child process and proxies it; this module stays free of
MuJoCo and Viser so that the backend can import the protocol below without loading either.
"""

#: The module the backend runs with ``python -m``.
VIEWER_MODULE = "frontend.viewer"
#: Printed on stdout, followed by the port, once the viewer's scene is built and it accepts clients.
READY_PREFIX = "simuser-replay: ready on 127.0.0.1 port "
#: The environment variable that gives the viewer its token: a command line is visible to every user.
TOKEN_ENV = "SIMUSER_REPLAY_TOKEN"
#: The header that must carry the token on every request to the viewer's port (the server's proxy sets it).
TOKEN_HEADER = "X-Simuser-Replay-Token"
