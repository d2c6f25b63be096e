"""The RViz view (config/scope_ros.rviz) against what the nodes publish, types and QoS."""

import os

from helpers import make_planner, wait_until
import yaml

VIEW = os.path.join(os.path.dirname(__file__), '..', 'config', 'scope_ros.rviz')

DISPLAY_TYPES = {'rviz_default_plugins/Path': 'nav_msgs/msg/Path',
                 'rviz_default_plugins/MarkerArray': 'visualization_msgs/msg/MarkerArray',
                 'rviz_default_plugins/Pose': 'geometry_msgs/msg/PoseStamped'}
"""The message type each RViz display class subscribes to."""

SHOWN = {'/current_shape', '/target_shape', '/planned_shapes', '/left_gripper/path',
         '/right_gripper/path', '/left_gripper/waypoint', '/right_gripper/waypoint'}
"""What the view must show: the shapes, the plan, both grippers' paths and waypoints."""


def displays():
    """Return the view's displays that subscribe to a topic."""
    with open(VIEW, encoding='utf-8') as stream:
        view = yaml.safe_load(stream)
    return view, [d for d in view['Visualization Manager']['Displays'] if 'Topic' in d]


def test_every_topic_of_the_view_is_published_with_its_type_and_a_compatible_qos(ros):
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
    from scope_ros.ros import interface
    from scope_ros.ros.mock_gripper_node import MockGripperNode
    from scope_ros.tools.send_target import TargetSender
    view, shown = displays()
    assert {d['Topic']['Value'] for d in shown} == SHOWN
    planner = make_planner(ros)
    mock = ros.add(MockGripperNode(context=ros.context))
    sender = ros.add(TargetSender(interface.TARGET_SHAPE, context=ros.context))
    nodes = (planner, mock, sender)

    def published():
        return {topic: types for node in nodes for topic, types in
                node.get_publisher_names_and_types_by_node(node.get_name(),
                                                           node.get_namespace())}
    assert wait_until(lambda: SHOWN <= set(published()))
    types = published()
    for display in shown:
        topic = display['Topic']['Value']
        assert types[topic] == [DISPLAY_TYPES[display['Class']]], topic
        # A subscription gets nothing from a publisher offering less than it asks for.
        offered = [info.qos_profile for info in planner.get_publishers_info_by_topic(topic)
                   if info.node_name in {n.get_name() for n in nodes}]
        assert offered, topic
        for qos in offered:
            if display['Topic']['Durability Policy'] == 'Transient Local':
                assert qos.durability == DurabilityPolicy.TRANSIENT_LOCAL, topic
            if display['Topic']['Reliability Policy'] == 'Reliable':
                assert qos.reliability == ReliabilityPolicy.RELIABLE, topic
    # The plan is latched: a view opened after it must still be sent it.
    latched = {d['Topic']['Value'] for d in shown
               if d['Topic']['Durability Policy'] == 'Transient Local'}
    assert latched == {'/planned_shapes', '/left_gripper/path', '/right_gripper/path'}
    # In the frame the mock (and a default set-up) publishes the shapes in.
    assert view['Visualization Manager']['Global Options']['Fixed Frame'] == \
        mock.get_parameter('frame_id').value
