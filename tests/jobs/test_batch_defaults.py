"""A batch spec's defaults and names: an unknown key blamed on [defaults], a default
applied only to the kinds of job that have it, two jobs of one name refused.

(From the new-user review: each defect pinned by the behaviour that fixes it.)"""


from cli_helpers import one_error, run_cli

# ---------------------------------------------------------------- 13. batch spec


def test_an_unknown_key_in_defaults_is_blamed_on_defaults(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('[defaults]\nrecrod = 64\n\n[[job]]\nname = "t"\nkind = "trajectory"\n'
                    'out = "t.h5"\nomega = 0.6\nF = 0.1\neps = 0.25\n')
    code, stdout, err = run_cli(["batch", str(spec)], capsys)
    one_error(code, stdout, err, "[defaults]: unknown key 'recrod'")
    assert "job 1" not in err


def test_a_default_applies_only_to_the_kinds_of_job_that_have_it(tmp_path, capsys):
    from taichi_gear.jobs.batch_spec import load_spec

    spec = tmp_path / "s.toml"
    spec.write_text('[defaults]\nics = 2\nrecord = 64\n\n'
                    '[[job]]\nname = "t"\nkind = "trajectory"\nout = "t.h5"\nomega = 0.6\n'
                    'F = 0.1\neps = 0.25\n\n'
                    '[[job]]\nname = "m"\nkind = "map"\nout = "m.h5"\nx = "omega:0.5:2:4"\n'
                    'y = "F:0.05:0.2:3"\n')
    trajectory, mapping = load_spec(spec)
    assert trajectory.numerics.record == mapping.numerics.record == 64
    assert mapping.options["ics"].count == 2 and "ics" not in trajectory.options


def test_two_jobs_with_one_name_are_refused(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    job = ('[[job]]\nname = "same"\nkind = "trajectory"\nout = "{out}"\nomega = 0.6\n'
           'F = 0.1\neps = 0.25\n')
    spec.write_text(job.format(out="a.h5") + "\n" + job.format(out="b.h5"))
    code, stdout, err = run_cli(["batch", str(spec)], capsys)
    one_error(code, stdout, err, "job 2 ('same'): key 'name': 'same' is the name of job 1")
