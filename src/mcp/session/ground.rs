//! `ground`: faces of the current panorama to the VLM, each box lifted with the lidar.

use super::*;

impl Session {
    // ---- ground ------------------------------------------------------------------------------

    /// `ground(phrase)`: faces of the current panorama to the VLM, each box lifted with the lidar.
    pub async fn ground(
        &mut self,
        phrase: &str,
        grounder: &dyn Grounder,
    ) -> Result<GroundOutput, Refusal> {
        self.sync();
        self.note_phrase(phrase);
        let Some(frame) = self.platform.capture_image() else {
            return Err(Refusal::new(
                "no_camera_frame",
                "no camera image has arrived yet",
                "Wait a moment and call ground again.",
            ));
        };
        self.world.ingest(frame);
        self.sync();
        if self.world.received.scans == 0 {
            return Err(Refusal::new(
                "no_scan",
                "no lidar scan has arrived yet, so nothing can be measured",
                "Wait a moment and call ground again.",
            ));
        }
        let Some(img) = self.world.image.clone() else {
            return Err(Refusal::new(
                "no_camera_frame",
                "no camera image is held",
                "Wait a moment and call ground again.",
            ));
        };
        // The frame carries the sensor pose at its stamp (the platform looks it up in odometry).
        let pose = img.pose;
        let fp = self.face_params();
        let faces = faces(&img.image, &fp).map_err(|e| {
            Refusal::new(
                "bad_camera_frame",
                e.to_string(),
                "The camera image could not be used; call ground again.",
            )
        })?;
        let format = grounder.face_format();
        let mut encoded = Vec::with_capacity(faces.len());
        for f in &faces {
            encoded.push(f.encode(format).map_err(|e| {
                Refusal::new("bad_camera_frame", e.to_string(), "Call ground again.")
            })?);
        }
        // Ask about every face at once; answers are used in face order, so the result does not
        // depend on which reply came first.
        let answers =
            futures::future::join_all(encoded.iter().map(|e| grounder.ground(phrase, e))).await;
        let mut per_face = Vec::with_capacity(answers.len());
        for a in answers {
            match a {
                Ok(boxes) => per_face.push(boxes),
                Err(e) => return Err(Refusal::new(e.code(), e.to_string(), e.hint())),
            }
        }
        self.trace("vlm_boxes", json!({ "phrase": phrase, "per_face": per_face.iter().map(Vec::len).collect::<Vec<_>>() }));

        let params = self.config.lift;
        let cam_z = self.config.lift.camera_offset_z_m;
        let mut order: Vec<Handle> = Vec::new();
        let mut info: BTreeMap<Handle, Sighting> = BTreeMap::new();
        let mut unmeasured_seen: Vec<(String, Bearing, Handle)> = Vec::new();
        for (face, boxes) in faces.iter().zip(&per_face) {
            for b in boxes {
                let l = lift(
                    &self.world.scan_map,
                    &self.priors,
                    &params,
                    &LiftInput {
                        face: &face.model,
                        bbox_px: b.bbox_2d,
                        sensor_pose: pose,
                        camera_offset_z_m: cam_z,
                        label: &b.label,
                    },
                );
                let (handle, range, gate) = match &l.outcome {
                    LiftOutcome::Measured(m) if m.bbox.is_some() => {
                        let obs = Observation::measured(
                            &b.label,
                            b.confidence,
                            m.support.clone(),
                            img.stamp_ns,
                            Provenance::Ground,
                        );
                        let mut obs = obs;
                        obs.bearing = Some(l.bearing);
                        obs.view = Some(m.view);
                        (self.world.graph.observe(obs), Some(m.range_m), None)
                    }
                    other => {
                        let gate = match other {
                            LiftOutcome::Gated(g) => Some(g.code()),
                            LiftOutcome::Measured(_) => Some("too_few_points"),
                        };
                        // The same unmeasured thing seen in two overlapping faces: one handle.
                        let label = normalise_label(&b.label);
                        let dup = unmeasured_seen.iter().find(|(lab, br, _)| {
                            *lab == label
                                && wrap_angle(br.azimuth_rad - l.bearing.azimuth_rad).abs()
                                    < 3f64.to_radians()
                        });
                        let h = match dup {
                            Some((_, _, h)) => *h,
                            None => {
                                let h = self.world.graph.observe(Observation::unmeasured(
                                    &b.label,
                                    b.confidence,
                                    l.bearing,
                                    img.stamp_ns,
                                    Provenance::Ground,
                                ));
                                unmeasured_seen.push((label, l.bearing, h));
                                h
                            }
                        };
                        (h, None, gate)
                    }
                };
                if let std::collections::btree_map::Entry::Vacant(e) = info.entry(handle) {
                    order.push(handle);
                    e.insert(Sighting {
                        confidence: b.confidence,
                        range_m: range,
                        bearing: l.bearing,
                        gate,
                        face: face.index,
                    });
                }
            }
        }

        let mut candidates = Vec::new();
        let mut labels: Vec<String> = Vec::new();
        for h in &order {
            let Some(rec) = self.world.graph.get(*h) else {
                continue;
            };
            let Some(Sighting {
                confidence: conf,
                range_m: range,
                bearing,
                gate,
                face,
            }) = info.get(h).copied()
            else {
                continue;
            };
            labels.push(normalise_label(&rec.label));
            candidates.push(Candidate {
                handle: rec.handle.to_string(),
                label: rec.label.clone(),
                confidence: round(conf, 1000.0),
                measured: rec.measured(),
                range_m: range.map(|r| round(r, 100.0)),
                bearing_deg: round(
                    wrap_angle(bearing.azimuth_rad - pose.yaw_rad).to_degrees(),
                    10.0,
                ),
                elevation_deg: round(bearing.elevation_rad.to_degrees(), 10.0),
                bbox: rec.bbox.as_ref().map(BoxOut::from),
                gate: gate.map(str::to_string),
                face,
            });
        }
        let head = phrase
            .split_whitespace()
            .last()
            .map(normalise_label)
            .unwrap_or_default();
        let now = self.platform.now_ns();
        let live: Vec<Handle> = candidates
            .iter()
            .filter_map(|c| crate::handle::Handle::parse(&c.handle).ok())
            .collect();
        let parts = crate::perception::vocab::class_phrases(phrase);
        let matcher = self.matcher.clone();
        let earlier_seen: Vec<EarlierSeen> = self
            .world
            .graph
            .records()
            .filter(|r| !live.contains(&r.handle))
            .filter(|r| {
                let l = normalise_label(&r.label);
                labels.contains(&l)
                    || l == head
                    || l.ends_with(&format!(" {head}"))
                    || parts.iter().any(|p| matcher.same(&r.label, p))
            })
            .map(|r| EarlierSeen {
                handle: r.handle.to_string(),
                label: r.label.clone(),
                measured: r.measured(),
                bbox: r.bbox.as_ref().map(BoxOut::from),
                distance_m: r.bbox.map(|b| round(b.distance_xy(pose.xy()), 100.0)),
                last_seen_s_ago: round(now.saturating_sub(r.last_seen_ns) as f64 / 1e9, 10.0),
            })
            .collect();
        if candidates.is_empty() && earlier_seen.is_empty() {
            return Err(Refusal::new(
                "nothing_found",
                format!("no \"{phrase}\" is visible from here and none was seen before"),
                "Call explore to look elsewhere, or rephrase with a more common name for the object (\"sofa\" rather than \"settee\").",
            ));
        }
        let best_face = candidates.first().map(|c| c.face);
        let face = best_face.and_then(|i| faces.into_iter().find(|f| f.index == i));
        Ok(GroundOutput {
            result: GroundResult {
                phrase: phrase.to_string(),
                candidates,
                earlier_seen,
                robot: robot_pose(&pose),
            },
            face,
        })
    }
}
