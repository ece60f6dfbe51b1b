"""``python -m instrument.server [SCENE] [options]``: the same as ``rheo serve``."""

from instrument.server.cli import serve

if __name__ == "__main__":
    serve(prog_name="python -m instrument.server")
