"""What the command-line tests share: run `main` and read one `error:` line."""

from taichi_gear_cli.main import main

SHORT = ["--transient", "100", "--record", "64"]


def run_cli(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def one_error(code, out, err, *words):
    lines = err.strip().splitlines()
    assert code == 2, (code, out, err)
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert "Traceback" not in err
