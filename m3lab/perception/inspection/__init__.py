"""Section 3.4's inspection of the structure from one or more Kinect views.

    frame + pose guess --floor correction--> P_p --point-to-plane ICP against S_a--> P_v
    P_v --ray-traced virtual Kinect--> v_i per tile;  frame at P_v --> p_i per tile
    (p_i, v_i) --section 3.4.3's rules--> present / missing / occluded

`inspect_view` does one view; `inspect_views` merges several into one state per tile and the
sensing vector q^s of section 3.5. Nothing here reads a simulator's truth: the inputs are depth
frames, the pose the robot believes it has, and the structure the robots believe they built.
"""

from m3lab.perception.inspection.classify import ClassifySettings, TileState, classify, merge_states, sensing_vector
from m3lab.perception.inspection.pipeline import InspectionSettings, ViewInspection, inspect_view, inspect_views
from m3lab.perception.inspection.virtual import VirtualStructure

__all__ = ["ClassifySettings", "InspectionSettings", "TileState", "ViewInspection", "VirtualStructure", "classify",
           "inspect_view", "inspect_views", "merge_states", "sensing_vector"]
