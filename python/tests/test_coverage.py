"""Every public name of the package, and every public member of its classes, has a test:
the table names the tests, and this file fails when a name has none (a new binding without
a test, or a test renamed away from it)."""

import importlib
import inspect
import pathlib
import re
import sys

import ultrapose as u

# name -> tests ("module::function") that check it against the CLI, a closed form or its
# errors.
COVERED = {
    "Installation.calibration_rows": [
        "test_robot_calibration::test_calibration_rows_match_the_cli",
        "test_robot_calibration::test_calibration_rows_errors",
        "test_robot_calibration::test_calibration_rows_of_a_urdf_run_match_the_cli",
    ],
    "Installation": ['test_acoustics::test_locate_matches_the_cli', 'test_calibration::test_calibrate_mics_matches_the_cli'],
    "Installation.from_files": ['test_acoustics::test_locate_matches_the_cli', 'test_tracking::test_tracker_step_follows_the_truth'],
    "Installation.from_toml": [
        "test_tracking::test_installation_from_toml_with_a_noise_model",'test_calibration::test_calibrate_mics_matches_the_cli', 'test_tracking::test_installation_from_toml_errors_name_the_file'],
    "Installation.hardware_delay_s": ['test_tracking::test_tracker_step_follows_the_truth', 'test_tracking::test_installation_properties'],
    "Installation.locate": ['test_acoustics::test_locate_recovers_the_sender_and_its_covariance_is_eq_7_4', 'test_acoustics::test_locate_matches_the_cli'],
    "Installation.microphone_names": ['test_acoustics::test_locate_matches_the_cli', 'test_calibration::test_calibrate_mics_matches_the_cli'],
    "Installation.microphone_positions": ['test_calibration::test_calibrate_mics_matches_the_cli', 'test_tracking::test_installation_properties'],
    "Installation.reference_names": ['test_tracking::test_installation_properties'],
    "Installation.tof_std_s": ['test_tracking::test_installation_properties'],
    "Installation.track": ['test_tracking::test_track_matches_the_cli', 'test_tracking::test_track_text_equals_track_path'],
    "Installation.track_stream": ['test_tracking::test_track_stream_matches_the_cli', 'test_tracking::test_track_stream_errors_are_located'],
    "Installation.tracker": ['test_tracking::test_tracker_step_follows_the_truth', 'test_tracking::test_tracker_step_shape_error'],
    "Robot": ['test_kinematics::test_forward_kp1_matches_cli', 'test_kinematics::test_jacobian_matches_cli'],
    "Robot.forward": ['test_kinematics::test_forward_kp1_matches_cli', 'test_kinematics::test_inverse_matches_cli_and_round_trips'],
    "Robot.from_toml": ['test_kinematics::test_dh_robot_file_matches_cli'],
    "Robot.inverse": ['test_kinematics::test_inverse_matches_cli_and_round_trips', 'test_kinematics::test_inverse_near_picks_the_nearest_configuration'],
    "Robot.jacobian": ['test_kinematics::test_jacobian_matches_cli', 'test_kinematics::test_dh_robot_file_matches_cli'],
    "Robot.joint_count": ['test_kinematics::test_dh_robot_file_matches_cli'],
    "Robot.limits": ['test_kinematics::test_dh_robot_file_matches_cli'],
    "Robot.puma600": ['test_kinematics::test_forward_kp1_matches_cli', 'test_kinematics::test_jacobian_matches_cli'],
    "TrackStream": ["test_tracking::test_track_stream_matches_the_cli"],
    "TrackStream.summary": ['test_tracking::test_track_stream_matches_the_cli'],
    "TrackStream.take_warnings": ['test_tracking::test_track_stream_matches_the_cli'],
    "Tracker": ["test_tracking::test_tracker_with_reference_senders_matches_the_cli"],
    "Tracker.hardware_delay_s": ['test_tracking::test_tracker_step_follows_the_truth', 'test_tracking::test_installation_properties'],
    "Tracker.n_channels": ['test_tracking::test_tracker_step_follows_the_truth'],
    "Tracker.n_references": ['test_tracking::test_tracker_with_reference_senders_matches_the_cli'],
    "Tracker.push_reference": ['test_tracking::test_tracker_with_reference_senders_matches_the_cli', 'test_tracking::test_tracker_explicit_reference_readings'],
    "Tracker.step": ['test_tracking::test_tracker_step_follows_the_truth', 'test_tracking::test_tracker_step_shape_error'],
    "UltraposeError": ['test_acoustics::test_sound_speed_is_eq_1_4', 'test_acoustics::test_tof_is_distance_over_speed_plus_delay'],
    "calibration_plan": [
        "test_robot_calibration::test_calibration_plan_matches_the_cli",
        "test_robot_calibration::test_calibration_plan_errors",
        "test_robot_calibration::test_plan_simulate_solve_of_a_urdf_arm_match_the_cli",
    ],
    "simulate_calibration": [
        "test_robot_calibration::test_simulate_calibration_matches_the_cli",
        "test_robot_calibration::test_simulate_calibration_errors",
        "test_robot_calibration::test_plan_simulate_solve_of_a_urdf_arm_match_the_cli",
    ],
    "solve_calibration": [
        "test_robot_calibration::test_solve_calibration_matches_the_cli",
        "test_robot_calibration::test_solve_calibration_errors",
        "test_robot_calibration::test_plan_simulate_solve_of_a_urdf_arm_match_the_cli",
    ],
    "calibrate_mics": ['test_calibration::test_calibrate_mics_matches_the_cli', 'test_calibration::test_calibrate_mics_toml_equals_the_cli'],
    "kinematic_errors": ['test_kinematics::test_forward_kp1_matches_cli', 'test_kinematics::test_kinematic_errors_names'],
    "locate": ['test_acoustics::test_locate_recovers_the_sender_and_its_covariance_is_eq_7_4', 'test_acoustics::test_locate_error_names_the_row'],
    "margins": ['test_turbulence_control::test_margins_thesis_design_is_robustly_stable'],
    "montecarlo": ['test_simulation::test_montecarlo_matches_the_cli', 'test_simulation::test_montecarlo_is_thread_count_independent'],
    "noise_fit": ['test_noise::test_noise_fit_matches_the_cli', 'test_noise::test_noise_fit_errors'],
    "place_microphones": ['test_acoustics::test_place_microphones_table_7_1'],
    "presets": ['test_simulation::test_presets_are_listed', 'test_simulation::test_presets_list_the_open_loop_presets'],
    "ray_covariance": ['test_noise::test_realize_noise_has_the_covariance_of_nc1', 'test_noise::test_realize_noise_from_a_noise_model_file'],
    "read_noise_model": ['test_noise::test_realize_noise_from_a_noise_model_file', 'test_noise::test_read_noise_model_matches_the_file'],
    "realize_noise": ['test_noise::test_realize_noise_shape_and_seed', 'test_noise::test_realize_noise_from_a_noise_model_file'],
    "rst_design": ['test_turbulence_control::test_rst_design_is_the_thesis_regulator', 'test_turbulence_control::test_margins_thesis_design_is_robustly_stable'],
    "run_seed": ['test_simulation::test_montecarlo_matches_the_cli'],
    "simulate": ['test_simulation::test_simulate_matches_the_cli', 'test_simulation::test_simulate_from_toml_text', 'test_simulation::test_simulate_from_a_dict_equals_the_text'],
    "sound_speed": ['test_acoustics::test_sound_speed_is_eq_1_4'],
    "from_control_tf": [
        "test_turbulence_control::test_control_closes_the_inner_loop_to_hm",
        "test_turbulence_control::test_from_control_tf_reads_the_attributes_without_python_control",
    ],
    "to_control_tf": [
        'test_turbulence_control::test_to_control_tf',
        'test_turbulence_control::test_to_control_tf_without_python_control',
    ],
    "tof": ['test_acoustics::test_tof_is_distance_over_speed_plus_delay', 'test_acoustics::test_locate_recovers_the_sender_and_its_covariance_is_eq_7_4'],
}


def public_names():
    names = []
    for n in dir(u):
        if n.startswith("_") or inspect.ismodule(getattr(u, n)):
            continue
        names.append(n)
        obj = getattr(u, n)
        if inspect.isclass(obj) and not issubclass(obj, BaseException):
            names += [f"{n}.{m}" for m in dir(obj) if not m.startswith("_")]
    return names


def test_every_public_name_has_a_test():
    missing = [n for n in public_names() if not COVERED.get(n)]
    assert not missing, f"public names without a test in COVERED: {missing}"
    stale = sorted(set(COVERED) - set(public_names()))
    assert not stale, f"COVERED names no public name: {stale}"
    assert set(u.__all__) <= set(public_names())


def test_the_named_tests_exist_and_use_the_name():
    sys.path.insert(0, str(pathlib.Path(__file__).parent))
    for name, tests in COVERED.items():
        leaf = name.split(".")[-1]
        # A method is called as `.leaf`, a function as `u.leaf` (a class: its name or, for
        # the classes the package hands out, the method that makes one).
        for t in tests:
            module, function = t.split("::")
            source = inspect.getsource(getattr(importlib.import_module(module), function))
            if "." in name:
                assert re.search(r"\." + re.escape(leaf) + r"\b", source), (name, t)
            elif name not in ("Tracker", "TrackStream"):
                assert re.search(r"\bu\." + re.escape(leaf) + r"\b", source), (name, t)
