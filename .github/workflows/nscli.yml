# Guard a controller in CI with nscli: the tests, then `nscli check` of the suite against
# the committed baselines (README, "Guarding your controller in CI"). Copy this file to
# .github/workflows/ of your repository; keep the install and check steps, adapt the install
# line (the mypy, TSID, browser and Tests steps are this repository's own).
name: nscli

on:
  push:
  pull_request:

jobs:
  check:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
      - name: Install
        # this repository, with the versions the baselines were made with; in your own
        # repository: pip install -c results/constraints.txt "nscli @ <wheel, sdist or git URL>"
        # (README, "Use it in your project's CI"), and drop the Tests step if you have none;
        # the example plugin is this repository's (its tests run), not needed in yours
        run: python -m pip install -c results/constraints.txt -e ".[test]" -e examples/plugins/nscli-example
      - run: mypy nscli  # type check of nscli's own package ([tool.mypy] of pyproject.toml); not in yours
      - name: TSID environment (optional, only for the tsid method; without it its tests and the check's tsid runs are skipped)
        continue-on-error: true  # a failed setup (network, a build) must not turn the check red
        run: |
          nscli tsid setup --dir .venv-tsid
          echo "NSCLI_TSID_PYTHON=$PWD/.venv-tsid/bin/python" >> "$GITHUB_ENV"
      - name: Headless browser for the report page test (optional; the test skips without it)
        run: sudo apt-get update -qq && sudo apt-get install -y -qq chromium || true
      - name: Tests
        run: python -m pytest -q
      - name: Regression check against results/baselines
        # exit 4: a metric regressed or an expectation is broken; 5: a run could not run;
        # 1: a baseline is missing or unusable (run `nscli check --update`, commit it)
        run: nscli check --jobs 2 --brief --junit reports/nscli-check.xml --json reports/nscli-check.json
      - name: Upload the check reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: nscli-check
          path: reports/
          if-no-files-found: ignore
