# shellcheck shell=bash
# Shared helpers for scripts/test, scripts/serve and scripts/build-web.
# Source it, don't run it:  source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
#
# Every ensure_* function is idempotent and cheap when the tool is already
# there, and installs it otherwise (CI runs on a fresh machine).

# Repository root (this file lives in <root>/scripts/).
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export ROOT

# Tools installed by cargo/rustup live here; CI's environment may not have it
# on PATH yet.
CARGO_BIN="${CARGO_HOME:-$HOME/.cargo}/bin"
case ":$PATH:" in
  *":$CARGO_BIN:"*) ;;
  *) export PATH="$CARGO_BIN:$PATH" ;;
esac

CHROMIUM_BIN="${TRACKRIDE_CHROMIUM:-/usr/bin/chromium}"
CHROMEDRIVER_BIN="${CHROMEDRIVER:-/usr/bin/chromedriver}"
WASM_TARGET="wasm32-unknown-unknown"

# ---------------------------------------------------------------- output ---

if [[ -t 1 ]]; then
  _BOLD=$'\033[1m' _RED=$'\033[1;31m' _RESET=$'\033[0m'
else
  _BOLD="" _RED="" _RESET=""
fi

banner() {
  printf '\n%s==== %s ====%s\n' "$_BOLD" "$*" "$_RESET"
}

# Like banner, in red, on stderr.
alarm() {
  printf '\n%s%s%s\n' "$_RED" "$*" "$_RESET" >&2
}

info() {
  printf 'trackride: %s\n' "$*"
}

die() {
  printf 'trackride: error: %s\n' "$*" >&2
  exit 1
}

# ------------------------------------------------------------- versions ---

# Version of the `wasm-bindgen` crate locked in Cargo.lock. The CLI must match
# it exactly, so this is the one place the version is read from.
locked_wasm_bindgen_version() {
  local lock="$ROOT/Cargo.lock" v
  [[ -f "$lock" ]] || (cd "$ROOT" && cargo generate-lockfile)
  v="$(awk '
    $0 == "name = \"wasm-bindgen\"" { found = 1; next }
    found && /^version = / { gsub(/^version = "|"$/, ""); print; exit }
  ' "$lock")"
  [[ -n "$v" ]] || die "could not find the wasm-bindgen version in $lock"
  printf '%s\n' "$v"
}

# Crate version from Cargo.toml (the [package] section).
crate_version() {
  awk '
    /^\[/ { in_pkg = ($0 == "[package]") }
    in_pkg && /^version *= */ { sub(/^version *= *"/, ""); sub(/".*$/, ""); print; exit }
  ' "$ROOT/Cargo.toml"
}

# ----------------------------------------------------------------- rust ---

ensure_rust_components() {
  command -v cargo >/dev/null || die "cargo not found (install Rust via rustup)"
  if ! cargo fmt --version >/dev/null 2>&1; then
    info "installing rustfmt"
    rustup component add rustfmt
  fi
  if ! cargo clippy --version >/dev/null 2>&1; then
    info "installing clippy"
    rustup component add clippy
  fi
}

ensure_wasm_target() {
  if ! rustup target list --installed | grep -qx "$WASM_TARGET"; then
    info "installing Rust target $WASM_TARGET"
    rustup target add "$WASM_TARGET"
  fi
}

# Prints the installed version of a wasm-bindgen CLI binary, or nothing.
_tool_version() {
  "$1" --version 2>/dev/null | awk '{ print $2; exit }' || true
}

_wasm_bindgen_cli_ok() {
  local want="$1"
  [[ "$(_tool_version wasm-bindgen)" == "$want" ]] &&
    [[ "$(_tool_version wasm-bindgen-test-runner)" == "$want" ]]
}

# wasm-bindgen-cli (wasm-bindgen + wasm-bindgen-test-runner) at exactly the
# version in Cargo.lock. Installed WITHOUT --locked on purpose: one of the
# CLI's locked dependencies is not available from the registry.
ensure_wasm_bindgen_cli() {
  local want
  want="$(locked_wasm_bindgen_version)"
  _wasm_bindgen_cli_ok "$want" && return 0

  # If another `cargo install wasm-bindgen-cli` is already running on this
  # machine, wait for it instead of compiling the same thing twice.
  if command -v pgrep >/dev/null; then
    local waited=0
    while pgrep -f 'cargo install .*wasm-bindgen-cli' >/dev/null && ((waited < 1800)); do
      ((waited == 0)) && info "waiting for a wasm-bindgen-cli install already in progress"
      sleep 10
      waited=$((waited + 10))
    done
    _wasm_bindgen_cli_ok "$want" && return 0
  fi

  info "installing wasm-bindgen-cli $want (have: $(_tool_version wasm-bindgen || true))"
  cargo install --force wasm-bindgen-cli --version "$want"
  _wasm_bindgen_cli_ok "$want" ||
    die "wasm-bindgen-cli $want was installed but 'wasm-bindgen --version' disagrees (PATH: $PATH)"
}

# ------------------------------------------------------------- chromium ---

_as_root() {
  if [[ "$(id -u)" == 0 ]]; then
    "$@"
  elif command -v sudo >/dev/null; then
    sudo "$@"
  else
    die "need root to run: $*"
  fi
}

# Debian packages, by apt, as root.
_apt_install() {
  _as_root apt-get update
  _as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y "$@"
}

ensure_chromium() {
  if [[ -x "$CHROMIUM_BIN" && -x "$CHROMEDRIVER_BIN" ]]; then
    return 0
  fi
  info "installing chromium + chromium-driver via apt"
  _apt_install chromium chromium-driver
  [[ -x "$CHROMIUM_BIN" ]] || die "chromium not found at $CHROMIUM_BIN after install"
  [[ -x "$CHROMEDRIVER_BIN" ]] || die "chromedriver not found at $CHROMEDRIVER_BIN after install"
}

# valgrind (callgrind), for scripts/count-instructions only.
ensure_valgrind() {
  command -v valgrind >/dev/null && return 0
  info "installing valgrind via apt"
  _apt_install valgrind
  command -v valgrind >/dev/null || die "valgrind not found after install"
}

# ----------------------------------------------------------------- node ---

# npm ci, skipped when node_modules already matches package-lock.json.
ensure_node_modules() {
  command -v npm >/dev/null || die "npm not found (need node >= 20)"
  local stamp="$ROOT/node_modules/.trackride-installed"
  if [[ -f "$ROOT/package-lock.json" ]]; then
    if [[ -f "$stamp" ]] && cmp -s "$ROOT/package-lock.json" "$stamp"; then
      return 0
    fi
    info "npm ci"
    (cd "$ROOT" && npm ci --no-audit --no-fund)
    cp "$ROOT/package-lock.json" "$stamp"
  else
    info "npm install (no package-lock.json)"
    (cd "$ROOT" && npm install --no-audit --no-fund)
    cp "$ROOT/package-lock.json" "$stamp" 2>/dev/null || true
  fi
}

# ------------------------------------------------------------ bundles ---

# Everything needed to build the web bundle.
ensure_web_tools() {
  ensure_wasm_target
  ensure_wasm_bindgen_cli
  ensure_node_modules
}

# Everything scripts/test needs.
ensure_all_tools() {
  ensure_rust_components
  ensure_web_tools
  ensure_chromium
}
