"""The example scenarios, installed as ``crane_mj.scenarios`` (package data:
the ``*.toml`` files). ``crane_mj.load_scenario("realistic")`` loads one by
name; ``crane-mj scenarios`` lists them."""
