import sys

from sim.devices.mjcf import main

sys.exit(main())
