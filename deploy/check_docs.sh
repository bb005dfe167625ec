#!/usr/bin/env bash
# Checks that the documentation and the code comments read as a reference, not as a lab
# notebook: history lives in git. One line per hit, "file:line: matched text", then exit 1;
# "check_docs: ok (N files)" and exit 0 when the tree is clean.
#
#   deploy/check_docs.sh            the whole tree (build*/, out/ and .git/ are skipped)
#   deploy/check_docs.sh FILE...    only these files (same rules)
#
# Scanned: docs/*.md and every README.md (prose outside fenced code blocks), and the comments of
# *.h *.cc *.proto (// and /* */, strings skipped) and *.sh *.cmake CMakeLists.txt *.toml *.supp
# (#).
# Rules, each reported with the text it matched:
#   - run history: "session 3", "session-2", "sessions'", "this/other/four sessions", "helper A",
#     "other helpers", a helper's letter as owner ("B's tuner", "A2's"), "issue #6", "the issue's",
#     "before/after this change";
#   - markdown prose only: a bare "#12" reference (not headings, code, or HTML entities);
#   - commit hashes: 7–40 hex digits with a letter and a digit after "commit"/"at"/"main" or in
#     parentheses ("(c0737e3, 63daa73)"); hex constants (0x...), decimal seeds and hashes in
#     test data do not qualify;
#   - design references: "DESIGN §n" anywhere in a scanned file (also outside comments: generated
#     text counts), and "DESIGN.md §n" whose n is not a numbered section of docs/DESIGN.md.
# Runs in well under a second on this tree; needs bash and perl (perl-base is essential on Debian).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

files=()
if [ "$#" -gt 0 ]; then
  files=("$@")
else
  while IFS= read -r -d '' f; do
    files+=("${f#./}")
  done < <(find . \( -path ./.git -o -path './build*' -o -path ./out \) -prune -o -type f \
    \( -path './docs/*.md' -o -name README.md -o -name '*.h' -o -name '*.cc' -o -name '*.proto' \
    -o -name '*.sh' -o -name '*.cmake' -o -name CMakeLists.txt -o -name '*.toml' \
    -o -name '*.supp' \) -print0 | sort -z)
fi

sections=""
if [ -f docs/DESIGN.md ]; then
  sections="$(sed -n 's/^## \([0-9][0-9]*\)\..*/\1/p' docs/DESIGN.md | tr '\n' ' ')"
fi

FMPC_DESIGN_SECTIONS="$sections" perl -e '
use strict;
use warnings;

my %section = map { $_ => 1 } split " ", ($ENV{FMPC_DESIGN_SECTIONS} // "");
my $hits = 0;
my $files = 0;

# A token of 7-40 lower-case hex digits counts as a commit hash only if it has a letter and a
# digit (decimal seeds and words like "defaced" do not).
sub hashlike { my $t = shift; return $t =~ /[a-f]/ && $t =~ /[0-9]/; }

sub report {
  my ($file, $line, $what) = @_;
  $what =~ s/\s+/ /g;
  print "$file:$line: $what\n";
  $hits++;
}

# History rules shared by markdown prose and comments. `$tail` is the previous line of the same
# paragraph or comment, so that a phrase broken across two lines is still found (reported at
# the line where it ends; a match inside the tail alone was reported with that line).
my @rules = (
  qr/(\bsessions?[-\s]+[0-9]+)/i,
  qr/(\bsessions?\x27)/i,
  qr/(\b(?:this|other|another|earlier|later|previous|same|two|three|four|five)\s+sessions?\b)/i,
  qr/(\bhelpers?\s+[A-Z]\b)/,
  qr/(\b(?:other|another|building)\s+helpers?\b)/i,
  qr/((?<![\w.\x27])[A-F][0-9]?\x27s\b)/,
  qr/(\bissues?\s+#?[0-9]+)/i,
  qr/(\bthe\s+(?:open\s+)?issue(?:\x27s|s)?\b(?!\s+(?:is|was|here|with)\b))/i,
  qr/(\b(?:before|after|since)\s+(?:this|that)\s+(?:change|session|fix)\b)/i,
);
# Hash rules: $1 is the text reported, $2 the hex token.
my @hash_rules = (
  qr/\b(commits?\b[^.;]{0,40}?\b([0-9a-f]{7,40}))\b/i,
  qr/\b((?:at|main)\s+([0-9a-f]{7,40}))\b/,
  qr/(\(\s*([0-9a-f]{7,40})\s*(?:[,)]|\s+(?:on\s+)?main\b))/,
);
my $maybe = qr/session|helper|issue|\x27s|before|after|since|[0-9a-f]{7}/i;

sub history {
  my ($file, $line, $text, $tail) = @_;
  $tail = defined $tail ? substr($tail, -60) : "";
  my $off = length($tail) + 1;
  my $all = "$tail\n$text";
  return unless $all =~ $maybe;
  for my $re (@rules) {
    while ($all =~ /$re/g) { report($file, $line, $1) if $+[1] > $off; }
  }
  for my $re (@hash_rules) {
    while ($all =~ /$re/g) { report($file, $line, $1) if $+[1] > $off && hashlike($2); }
  }
}

# "DESIGN §n" and "DESIGN.md §n" on one line, or broken after DESIGN / DESIGN.md.
my $prev_line = "";
sub design {
  my ($file, $line, $text) = @_;
  my $tail = substr($prev_line, -12);
  $prev_line = $text;
  return unless index($text, "DESIGN") >= 0 || ($tail =~ /DESIGN/ && index($text, "§") >= 0);
  my $off = length($tail) + 1;
  my $all = "$tail\n$text";
  while ($all =~ /(DESIGN\s+§\s*[0-9]*)/g) {
    report($file, $line, "$1 (use docs/DESIGN.md §n)") if $+[1] > $off;
  }
  if (%section) {
    while ($all =~ /(DESIGN\.md\s+§\s*([0-9]+))/g) {
      report($file, $line, "$1 (no such section in docs/DESIGN.md)") if $+[1] > $off && !$section{$2};
    }
  }
}

sub markdown {
  my ($file, $lines) = @_;
  my $fence = 0;
  my $n = 0;
  my $tail = "";
  for my $l (@$lines) {
    $n++;
    design($file, $n, $l);
    if ($l =~ /^\s*(```|~~~)/) { $fence = !$fence; $tail = ""; next; }
    next if $fence;
    my $prose = $l;
    $prose =~ s/`[^`]*`/ /g;  # inline code
    history($file, $n, $prose, $tail);
    $tail = $prose =~ /\S/ ? $prose : "";
    next if $l =~ /^\s{0,3}#/;  # a heading
    while ($prose =~ /(?:^|[^A-Za-z0-9_&])(#[0-9]{1,3})\b/g) { report($file, $n, $1); }
  }
}

sub c_like {
  my ($file, $lines) = @_;
  my $in_block = 0;
  my $raw_end;
  my $n = 0;
  my $tail = "";
  for my $l (@$lines) {
    $n++;
    design($file, $n, $l);
    if (!$in_block && !defined $raw_end && index($l, "/") < 0) { $tail = ""; next; }
    my $comment = "";
    pos($l) = 0;
    while (pos($l) < length $l) {
      if (defined $raw_end) {
        my $j = index($l, $raw_end, pos($l));
        last if $j < 0;
        pos($l) = $j + length $raw_end; undef $raw_end; next;
      }
      if ($in_block) {
        my $j = index($l, "*/", pos($l));
        if ($j < 0) { $comment .= substr($l, pos($l)); last; }
        $comment .= substr($l, pos($l), $j - pos($l)) . " "; pos($l) = $j + 2; $in_block = 0; next;
      }
      if ($l =~ m{\G//(.*)}gc) { $comment .= $1; last; }
      if ($l =~ m{\G/\*}gc) { $in_block = 1; next; }
      if ($l =~ m{\G(?<![\w])R"([^(\s"]{0,16})\(}gc) { $raw_end = ")$1\""; next; }
      next if $l =~ m{\G"(?:[^"\\]|\\.)*"}gc;        # string literal
      next if $l =~ m{\G(?<![0-9A-Fa-f])\x27(?:\\.[^\x27]*|[^\x27\\])\x27}gc;  # char literal
      next if $l =~ m{\G[^/"\x27R]+}gc;
      pos($l) = pos($l) + 1;
    }
    if ($comment ne "") { history($file, $n, $comment, $tail); $tail = $comment; } else { $tail = ""; }
  }
}

sub hash_like {
  my ($file, $lines) = @_;
  my $n = 0;
  my $tail = "";
  for my $l (@$lines) {
    $n++;
    design($file, $n, $l);
    if (index($l, "#") < 0 || ($n == 1 && $l =~ /^#!/)) { $tail = ""; next; }
    # The first # outside quotes that starts the line or follows a blank ($#, ${#x} do not).
    if ($l =~ /^(?:[^"\x27#\s]+|\s+|"(?:[^"\\]|\\.)*"|\x27[^\x27]*\x27|(?<=\S)#)*?(?:^|(?<=\s))#(.*)$/) {
      history($file, $n, $1, $tail);
      $tail = $1;
    } else {
      $tail = "";
    }
  }
}

for my $file (@ARGV) {
  next if $file eq "deploy/check_docs.sh";  # its own rule descriptions
  open(my $fh, "<", $file) or die "check_docs: cannot read $file: $!\n";
  my @lines = <$fh>;
  close $fh;
  chomp @lines;
  $files++;
  if ($file =~ /\.md$/) { markdown($file, \@lines); }
  elsif ($file =~ /\.(?:h|cc|proto)$/) { c_like($file, \@lines); }
  else { hash_like($file, \@lines); }
}

if ($hits) {
  print "check_docs: $hits hit(s) in $files files: state facts, not history (history lives in git)\n";
  exit 1;
}
print "check_docs: ok ($files files)\n";
' "${files[@]}"
