"""ringgyro: a virtual ring-type MEMS vibratory gyroscope for ROS 2."""
import os

# NumPy's OpenBLAS starts a thread per core and keeps them spinning after every product, and ours are
# 4x4 to 16x16 matrices: one thread unless the user set otherwise (0.13 s of CPU per 600 s envelope run
# here, a second core busy in the node). Takes effect when ringgyro_ros is imported before NumPy, as
# in the executables and the Monte Carlo workers.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
