#!/usr/bin/env bash
# Summarises a roundtrip.sh TSV: per (K, sign, watertight) the median and worst of the
# paper-protocol and surface-protocol Chamfer-L1 and F-score.
set -euo pipefail
tsv=$1
printf '%-5s %-13s %-10s %4s | %-21s | %-17s | %-21s | %-17s | %-21s | %s\n' K sign watertight n \
  "paper CD median/worst" "paper F med/worst" "surf CD median/worst" "surf F med/worst" \
  "out->in CD med/worst" "out->in precision mean"
for group in yes no; do
  tail -n +2 "$tsv" | awk -F'\t' -v g=$group '$2==g' | cut -f4,5 | sort -u | sort -n | while read -r k s; do
    tail -n +2 "$tsv" | awk -F'\t' -v g=$group -v k="$k" -v s="$s" '$2==g && $4==k && $5==s' >"$tsv.sel"
    n=$(wc -l <"$tsv.sel")
    med() { cut -f"$1" "$tsv.sel" | sort -g | awk '{a[NR]=$1} END{print (NR%2)?a[(NR+1)/2]:(a[NR/2]+a[NR/2+1])/2}'; }
    worst_hi() { cut -f"$1" "$tsv.sel" | sort -g | tail -1; }
    worst_lo() { cut -f"$1" "$tsv.sel" | sort -g | head -1; }
    mean() { cut -f"$1" "$tsv.sel" | awk '{s+=$1} END{print s/NR}'; }
    printf '%-5s %-13s %-10s %4s | %9.3g / %9.3g | %7.4f / %7.4f | %9.3g / %9.3g | %7.4f / %7.4f | %9.3g / %9.3g | %.4f\n' \
      "$k" "$s" "$group" "$n" "$(med 8)" "$(worst_hi 8)" "$(med 9)" "$(worst_lo 9)" "$(med 10)" "$(worst_hi 10)" \
      "$(med 11)" "$(worst_lo 11)" "$(med 15)" "$(worst_hi 15)" "$(mean 13)"
    rm -f "$tsv.sel"
  done
done
