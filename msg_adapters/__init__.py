"""Every conversion between ROS messages and the ROS-free core lives here.

Installed as ``sngnn_ros.msg_adapters`` (setup.py maps this folder into the
package). Message in -> plain dataclass / numpy out, and back; bad messages
raise `AdapterError` with the reason. Nothing here talks to a ROS graph.
"""

from .common import AdapterError, Stamped, header_of, make_header, ns_to_stamp, stamp_to_ns
from .geometry import (
    entities_to_pose_array,
    polygon_to_room,
    pose_array_to_entities,
    pose_stamped_to_xyyaw,
    pose_to_xyyaw,
    quaternion_to_yaw,
    room_to_polygon,
    xyyaw_to_pose_stamped,
    yaw_to_quaternion,
)
from .interactions import interactions_from_msg, interactions_to_msg
from .occupancy_grid import (
    costmap_to_occupancy_grid,
    occupancy_grid_to_cost,
    occupancy_grid_to_map,
    occupancy_grid_update_to_update,
)
from .service import fill_response, pose_stamps_from_request, poses_from_request

__all__ = [
    "AdapterError",
    "Stamped",
    "costmap_to_occupancy_grid",
    "entities_to_pose_array",
    "fill_response",
    "header_of",
    "interactions_from_msg",
    "interactions_to_msg",
    "make_header",
    "ns_to_stamp",
    "occupancy_grid_to_cost",
    "occupancy_grid_to_map",
    "occupancy_grid_update_to_update",
    "polygon_to_room",
    "pose_array_to_entities",
    "pose_stamps_from_request",
    "pose_stamped_to_xyyaw",
    "pose_to_xyyaw",
    "poses_from_request",
    "quaternion_to_yaw",
    "room_to_polygon",
    "stamp_to_ns",
    "xyyaw_to_pose_stamped",
    "yaw_to_quaternion",
]
