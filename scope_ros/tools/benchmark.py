"""
The benchmark's command line (``ros2 run scope_ros benchmark``; ``make benchmark``).

One mode per module of :mod:`scope_ros.tools.bench`: the paper's comparison (the default:
every method on the paper's four tasks, side by side in one process), ``--scaling`` (time and
memory per plan over N x T), ``--active-cones`` (SCOPE where its cones bind, beside Clarabel
and cvxpy) and ``--ros-latency`` (the installed planner over DDS). Each writes CSV and Markdown
(and figures) to ``--output-dir`` and prints its table.
"""

import argparse
import os
import sys

from scope_ros.core.blas import limit_blas_threads
from scope_ros.sim import tasks
from scope_ros.tools.report import machine_description, progress, publish, write_csv


def parse_args(argv):
    """Parse the benchmark's command line."""
    parser = argparse.ArgumentParser(prog='benchmark', description=__doc__.split('\n')[1])
    parser.add_argument('--num-points', '-N', type=int, default=20, help='N (default 20)')
    parser.add_argument('--num-steps', '-T', type=int, default=20, help='T (default 20)')
    parser.add_argument('--repeats', type=int, default=20,
                        help='timed repeats after the warm-up call (default 20; the energy '
                        'baseline runs a fifth as many, at least one)')
    parser.add_argument('--tasks', nargs='+', default=list(tasks.TASKS),
                        choices=list(tasks.TASKS), help='tasks (default: all four)')
    parser.add_argument('--output-dir', default='output/benchmark',
                        help='where CSV, Markdown and figures go (default output/benchmark)')
    parser.add_argument('--no-3d', action='store_true',
                        help='skip the 3D task (the target turned out of the plane)')
    parser.add_argument('--scaling', action='store_true',
                        help='also measure N in {20,50,100,200} x T in {20,50,100}')
    parser.add_argument('--scaling-methods', action='store_true',
                        help='scope_inextensible and scope_physical, both guides, at N x T up '
                        'to 200 x 200: planned counts, times and their growth')
    parser.add_argument('--scaling-only', action='store_true',
                        help='measure only the scaling grid (implies --scaling)')
    parser.add_argument('--ros-latency', action='store_true',
                        help='measure only the ROS latency: the installed planner in its own '
                        'process, 100 sequential targets over DDS, and one N = T = 500 plan')
    parser.add_argument('--active-cones', action='store_true',
                        help='measure only SCOPE where its cones bind: N = T = 20, 100 x 100, '
                        '200 x 100, cold and warm, beside Clarabel and plain cvxpy')
    parser.add_argument('--physical', action='store_true',
                        help='measure only scope_physical executed on MuJoCo: the four tasks '
                        'and three random targets, both guides, beside the energy baseline')
    parser.add_argument('--air', action='store_true',
                        help='measure only a cable in the air: hanging-cable tasks at three '
                        'stiffness-to-weight ratios, every 3D method planned and executed on '
                        "MuJoCo's hanging cable, then scope_physical at N x T up to 60 x 50")
    parser.add_argument('--shutdown', action='store_true',
                        help='measure only Ctrl-C: each method during long solves and the mock '
                        'while it streams, at least 30 fresh processes each, once and again')
    parser.add_argument('--shape-control', action='store_true',
                        help='measure only closed-loop shape control on a table (MuJoCo, '
                        'simulated time): open loop, replanning and feedback, over friction '
                        'and stiffness, for the four tasks and two random targets')
    return parser.parse_args(argv)


def paper_comparison(args, machine):
    """Run the paper's comparison (and the scaling grid with --scaling); return the report."""
    from scope_ros.tools.bench import scaling
    from scope_ros.tools.bench import tasks as bench
    rows = []
    for name in args.tasks:
        task_rows, plans = bench.run_task(name, args.num_points, args.num_steps, args.repeats)
        rows += task_rows
        bench.task_figure(os.path.join(args.output_dir, f'{name.replace("->", "_to_")}.png'),
                          name, plans)
    if not args.no_3d:
        for name in tasks.TASKS_3D:
            rows += bench.run_task_3d(name, args.num_points, args.num_steps, args.repeats)
    loops = [row for name in args.tasks
             for row in bench.closed_loop_rows(name, args.num_points, args.num_steps)]
    write_csv(os.path.join(args.output_dir, 'closed_loop.csv'), loops)
    text = bench.markdown(rows)
    text += ("\nOn the elastic rod, open loop and closed loop (replanning from the rod's shape "
             'after every step over the remaining steps; scope_physical replans from its last '
             'plan):\n\n')
    text += bench.closed_loop_markdown(loops)
    if args.scaling:
        text += '\nScaling (QSW -> HSW, angle guide; each point in a fresh process):\n\n'
        text += scaling.scaling_markdown(scaling.run_scaling(args.output_dir))
    publish(args.output_dir, 'results', text, rows, machine)
    print(f'written: {args.output_dir}/results.csv, results.md and one figure per task')


def main(argv=None):
    """Run the benchmark; print the table; write CSV, Markdown and figures."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    limit_blas_threads()
    os.makedirs(args.output_dir, exist_ok=True)
    machine = machine_description()
    if args.ros_latency:
        from scope_ros.tools.bench import latency
        progress('ROS latency: 100 sequential targets, then one N = T = 500 plan')
        rows = latency.sequential()
        text = latency.markdown(rows, latency.large())
        progress("ROS latency: rclpy's EventsExecutor, tried")
        text += '\n' + latency.events_markdown(latency.events_executor())
        publish(args.output_dir, 'ros_latency', text, rows, machine)
    elif args.active_cones:
        from scope_ros.tools.bench import active_cones
        rows = active_cones.run(progress=progress)
        publish(args.output_dir, 'active_cones', active_cones.markdown(rows), rows, machine)
    elif args.physical:
        from scope_ros.tools.bench import physical
        rows, plans = physical.run(args.num_points, args.num_steps, max(args.repeats // 2, 1))
        for name in dict.fromkeys(name for name, _ in plans):
            physical.figure(os.path.join(args.output_dir, 'physical_'
                                         + name.replace('->', '_to_').replace(' ', '_')
                                         + '.png'), name, plans)
        publish(args.output_dir, 'physical', physical.markdown(rows), rows, machine)
    elif args.air:
        from scope_ros.tools.bench import air
        rows, plans = air.run(args.num_steps, max(args.repeats // 4, 1))
        air.figure(os.path.join(args.output_dir, 'air.png'), plans)
        # Written once before the (long) sizes sweep, and again with it.
        publish(args.output_dir, 'air', air.markdown(rows), rows, machine)
        size_rows = air.sizes()
        publish(args.output_dir, 'air', air.markdown(rows, size_rows), rows + size_rows,
                machine)
    elif args.shutdown:
        from scope_ros.tools.bench import shutdown
        rows = shutdown.run(args.output_dir, max(args.repeats, 30), progress)
        publish(args.output_dir, 'shutdown', shutdown.markdown(rows), rows, machine)
    elif args.shape_control:
        from scope_ros.tools.bench import shape_control
        progress('shape control on a table: every case, friction, stiffness and mode, '
                 'in simulated time')
        rows = shape_control.sweep()
        shape_control.figure(os.path.join(args.output_dir, 'shape_control.png'), rows)
        publish(args.output_dir, 'shape_control', shape_control.markdown(rows),
                shape_control.csv_rows(rows), machine)
    elif args.scaling_only:
        from scope_ros.tools.bench import scaling
        publish(args.output_dir, 'scaling',
                scaling.scaling_markdown(scaling.run_scaling(args.output_dir)), None, machine)
    elif args.scaling_methods:
        from scope_ros.tools.bench import scaling
        rows = scaling.run_methods(args.output_dir)
        publish(args.output_dir, 'scaling_methods', scaling.methods_markdown(rows), None,
                machine)
    else:
        paper_comparison(args, machine)
    return 0


if __name__ == '__main__':
    sys.exit(main())
