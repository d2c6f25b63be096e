"""x."""


def main():
    """Run."""
    print("hi")
