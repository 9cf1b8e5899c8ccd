//! `noniso batch PAIRS --out DIR [--method ...] [--shard I/N] [--jobs J] [--gt-dir ...]` and
//! `noniso batch merge DIR... --out MERGED`: the pipeline over a collection (docs/batch.md).

use std::path::PathBuf;
use std::process::ExitCode;

use noniso_match::Stage;
use noniso_match::batch::{
    BatchOptions, GroundTruthDir, PairSpec, Shard, all_pairs, merge, read_pair_list, run_batch,
    test_pairs,
};
use serde_json::json;

use crate::common::{MeshFlags, RefineFlags};
use crate::util::{CliError, print_json};

/// Arguments of `noniso batch`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct Args {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Pair list: `source,target[,init][,landmarks]` per line (CSV or TSV; paths relative to
    /// the list's folder).
    pub pairs: Option<PathBuf>,
    /// Instead of a list: every ordered pair of the meshes in this folder.
    #[arg(long, conflicts_with_all = ["pairs", "test_pairs"])]
    pub all_pairs: Option<PathBuf>,
    /// Instead of a list: a benchmark's `test_pairs.txt` (shape names), meshes in --mesh-dir.
    #[arg(long, conflicts_with = "pairs")]
    pub test_pairs: Option<PathBuf>,
    /// Folder of the meshes named by --test-pairs (default: its `vtx_5k/` when present, else
    /// its own folder).
    #[arg(long, requires = "test_pairs")]
    pub mesh_dir: Option<PathBuf>,
    /// Output folder (maps/, reports/, results.csv, results.json, cumulative_error.svg).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Methods to chain, comma-separated.
    #[arg(long, default_value = "zoomout,dnd")]
    pub method: String,
    /// Run only shard I of N (pairs at list positions p with p mod N = I − 1).
    #[arg(long)]
    pub shard: Option<String>,
    /// Pairs run at the same time.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Ground truth folder: NAME.vts per mesh (1-based; NAME.sym.vts when present).
    #[arg(long)]
    pub gt_dir: Option<PathBuf>,
    /// Final ZoomOut size k.
    #[arg(long, default_value_t = 80)]
    pub k: usize,
    /// Size k0 of the starting functional map.
    #[arg(long, default_value_t = 20)]
    pub k0: usize,
    /// ZoomOut increment.
    #[arg(long, default_value_t = 1)]
    pub step: usize,
    /// Init and landmark files are 1-based.
    #[arg(long)]
    pub one_based: bool,
    /// Write vertex maps even when the chain ends in a precise map.
    #[arg(long)]
    pub vertex: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub refine: RefineFlags,
    #[command(flatten)]
    pub mesh_flags: MeshFlags,
}

/// Subcommands of `noniso batch`.
#[derive(Debug, clap::Subcommand)]
pub enum Command {
    /// Joins the result tables of several batch folders (e.g. shards).
    Merge {
        /// Batch output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Folder for the merged results.csv / results.json / plot.
        #[arg(long, default_value = "batch-merged")]
        out: PathBuf,
        /// Print the merged table as JSON.
        #[arg(long)]
        json: bool,
    },
}

pub fn run(a: Args) -> Result<ExitCode, CliError> {
    if let Some(Command::Merge { dirs, out, json }) = a.command {
        let rows = merge(&dirs, &out)?;
        let ok = rows.iter().filter(|r| r.status == "ok").count();
        if json {
            print_json(
                &json!({"output": out.display().to_string(), "pairs": rows.len(), "ok": ok, "rows": rows}),
            );
        } else {
            println!(
                "merged {} folders: {} pairs ({ok} ok) -> {}",
                dirs.len(),
                rows.len(),
                out.join("results.csv").display()
            );
        }
        return Ok(ExitCode::SUCCESS);
    }
    let out = a
        .out
        .clone()
        .ok_or("noniso batch needs --out DIR (or the `merge` subcommand)")?;
    let methods = Stage::parse_chain(&a.method)?;
    let pairs: Vec<PairSpec> = match (&a.pairs, &a.all_pairs, &a.test_pairs) {
        (Some(p), None, None) => read_pair_list(p)?,
        (None, Some(d), None) => all_pairs(d)?,
        (None, None, Some(f)) => {
            let dir = a.mesh_dir.clone().unwrap_or_else(|| {
                let base = f
                    .parent()
                    .unwrap_or(std::path::Path::new("."))
                    .to_path_buf();
                let v = base.join("vtx_5k");
                if v.is_dir() { v } else { base }
            });
            test_pairs(f, &dir)?
        }
        _ => return Err("give a pair list, --all-pairs DIR or --test-pairs FILE".into()),
    };
    if pairs.is_empty() {
        return Err("the pair list is empty".into());
    }
    let shard = a.shard.as_deref().map(Shard::parse).transpose()?;
    let mine = match shard {
        Some(s) => s.select(&pairs),
        None => pairs.clone(),
    };
    let mut opts = BatchOptions::new(methods);
    opts.matching.k = a.k;
    opts.matching.k0 = a.k0;
    opts.matching.zoomout_step = a.step;
    a.refine.apply(&mut opts.matching)?;
    opts.jobs = a.jobs.max(1);
    opts.ground_truth = a.gt_dir.clone().map(GroundTruthDir);
    opts.repair = a.mesh_flags.repair;
    opts.one_based = a.one_based;
    opts.vertex_maps = a.vertex;
    let quiet = a.json;
    let summary = run_batch(&mine, &out, &opts, &|e| {
        if quiet {
            return;
        }
        let r = e.result;
        let what = if e.skipped {
            "complete, skipped".to_string()
        } else if r.status == "ok" {
            match &r.evaluation {
                Some(ev) => format!(
                    "ok {:.2} s, geodesic_error.mean {:.4}",
                    r.seconds, ev.geodesic_error_mean
                ),
                None => format!("ok {:.2} s", r.seconds),
            }
        } else {
            format!("FAILED: {}", r.error.as_deref().unwrap_or("?"))
        };
        eprintln!("[{}/{}] {}: {what}", e.done, e.total, r.name);
    })?;
    let doc = json!({
        "output": out.display().to_string(),
        "shard": shard.map(|s| format!("{}/{}", s.index, s.count)),
        "pairs": summary.pairs,
        "ran": summary.ran,
        "skipped": summary.skipped,
        "failed": summary.failed,
        "bases_computed": summary.bases_computed,
        "jobs": opts.jobs,
        "timings": {"total_s": summary.seconds},
        "results": out.join("results.csv").display().to_string(),
    });
    if a.json {
        print_json(&doc);
    } else {
        println!(
            "batch: {} pairs ({} run, {} skipped as complete, {} failed), {} bases computed, {:.1} s -> {}",
            summary.pairs,
            summary.ran,
            summary.skipped,
            summary.failed,
            summary.bases_computed,
            summary.seconds,
            out.join("results.csv").display()
        );
    }
    Ok(if summary.failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
