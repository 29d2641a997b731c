"""What several test modules build with: synthetic episodes (:mod:`.episodes`), forged copies of
real ones (:mod:`.forgery`), ROS 2 bags of a simulated real trial (:mod:`.bags`), small models and
studies (:mod:`.models`, :mod:`.studies`) and legacy ``.npz`` files (:mod:`.legacy`). Test modules
import from here, never from each other."""
