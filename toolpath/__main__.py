from toolpath.cli import main

__all__ = ["main"]

if __name__ == "__main__":      # ``python -m toolpath``; importing it (pytest --doctest-modules) runs nothing
    main()
