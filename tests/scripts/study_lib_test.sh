#!/usr/bin/env bash
# scripts/study_lib.sh, pin_binary OUT NAME COMMIT FROM: a study pinned to a given commit records
# its full hash and copies the binary of another study pinned to the same commit; a folder pinned
# to another commit, or a COMMIT that is not one, is refused with both named and nothing written;
# a FROM pinned to another commit is not copied from (the commit is built instead).
set -euo pipefail
lib="$1"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

git -C "$work" init -q repo
cd "$work/repo"
git -c user.name=t -c user.email=t@t commit -q --allow-empty -m one
c1="$(git rev-parse HEAD)"
git -c user.name=t -c user.email=t@t commit -q --allow-empty -m two
c2="$(git rev-parse HEAD)"

pin() { ( source "$lib"; pin_binary "$@" ) 2>&1; }

mkdir -p from/.bin
echo "$c1" > from/.bin/commit
printf 'binary of c1' > from/.bin/tool; chmod +x from/.bin/tool

# Pinned by a short hash: the full hash is recorded and FROM's binary copied.
pin a tool "${c1:0:7}" from > /dev/null || fail "pinning a to c1 failed"
[ "$(cat a/.bin/commit)" = "$c1" ] || fail "a/.bin/commit is '$(cat a/.bin/commit)', expected $c1"
cmp -s a/.bin/tool from/.bin/tool || fail "a's binary is not from's"
[ -x a/.bin/tool ] || fail "a's binary is not executable"
# A second call changes nothing.
pin a tool "$c1" from > /dev/null || fail "the second call failed"
cmp -s a/.bin/tool from/.bin/tool || fail "the second call changed a's binary"

# A folder pinned to another commit is refused, its pin kept.
mkdir -p b/.bin; echo "$c2" > b/.bin/commit
rc=0; msg="$(pin b tool "$c1" from)" || rc=$?
[ "$rc" -eq 2 ] || fail "a mismatched pin exited $rc, expected 2"
[[ "$msg" == *"$c2"*"$c1"* ]] || fail "the refusal said '$msg'"
[ "$(cat b/.bin/commit)" = "$c2" ] && [ ! -e b/.bin/tool ] || fail "the refused call wrote to b"

# A COMMIT that is not a commit: refused before anything is written.
rc=0; msg="$(pin c tool nosuchcommit from)" || rc=$?
[ "$rc" -eq 2 ] || fail "a bad COMMIT exited $rc, expected 2"
[[ "$msg" == *"'nosuchcommit'"* ]] || fail "the refusal said '$msg'"
[ ! -e c ] || fail "the refused call created c"

# FROM pinned to another commit: not copied; the commit is built instead (which fails in this
# repository, which has no build scripts, and says so).
rc=0; msg="$(pin d tool "$c2" from)" || rc=$?
[ "$rc" -eq 2 ] || fail "the build of c2 exited $rc, expected 2"
[[ "$msg" == *"building tool at $c2 failed"* ]] || fail "the build failure said '$msg'"
[ ! -e d/.bin/tool ] || fail "d got from's binary of another commit"
[ "$(git worktree list | wc -l)" -eq 1 ] || fail "a worktree was left behind"
echo "study_lib_test: ok"
