//! A tiny ONNX writer for test models: just enough protobuf (varints and
//! length-delimited fields) to emit a `ModelProto` with one graph of standard operators,
//! float / int64 initializers and typed inputs and outputs. Field numbers are those of
//! `onnx.proto` (ONNX IR version 6, opset 11, where Unsqueeze and ReduceMean still take
//! their axes as attributes).

use std::path::Path;

/// IR version that goes with opset 11.
const IR_VERSION: u64 = 6;
/// Operator set of the default domain.
pub const OPSET: u64 = 11;

// onnx.proto field numbers.
const MODEL_IR_VERSION: u32 = 1;
const MODEL_PRODUCER_NAME: u32 = 2;
const MODEL_GRAPH: u32 = 7;
const MODEL_OPSET_IMPORT: u32 = 8;
const OPSET_VERSION: u32 = 2;
const GRAPH_NODE: u32 = 1;
const GRAPH_NAME: u32 = 2;
const GRAPH_INITIALIZER: u32 = 5;
const GRAPH_INPUT: u32 = 11;
const GRAPH_OUTPUT: u32 = 12;
const NODE_INPUT: u32 = 1;
const NODE_OUTPUT: u32 = 2;
const NODE_NAME: u32 = 3;
const NODE_OP_TYPE: u32 = 4;
const NODE_ATTRIBUTE: u32 = 5;
const ATTR_NAME: u32 = 1;
const ATTR_I: u32 = 3;
const ATTR_INTS: u32 = 8;
const ATTR_TYPE: u32 = 20;
const ATTR_TYPE_INT: u64 = 2;
const ATTR_TYPE_INTS: u64 = 7;
const TENSOR_DIMS: u32 = 1;
const TENSOR_DATA_TYPE: u32 = 2;
const TENSOR_NAME: u32 = 8;
const TENSOR_RAW_DATA: u32 = 9;
const VALUE_INFO_NAME: u32 = 1;
const VALUE_INFO_TYPE: u32 = 2;
const TYPE_TENSOR: u32 = 1;
const TYPE_TENSOR_ELEM_TYPE: u32 = 1;
const TYPE_TENSOR_SHAPE: u32 = 2;
const SHAPE_DIM: u32 = 1;
const DIM_VALUE: u32 = 1;
const DIM_PARAM: u32 = 2;

/// TensorProto.DataType values.
#[derive(Debug, Clone, Copy)]
pub enum Elem {
    F32 = 1,
    I64 = 7,
}

/// A dimension of a graph input or output.
#[derive(Debug, Clone, Copy)]
pub enum Dim {
    Fixed(i64),
    Named(&'static str),
}

pub use Dim::{Fixed, Named};

/// A node attribute.
#[derive(Debug, Clone)]
pub enum Attr {
    Int(&'static str, i64),
    Ints(&'static str, Vec<i64>),
}

#[derive(Default)]
struct Message(Vec<u8>);

impl Message {
    fn varint(&mut self, mut v: u64) {
        loop {
            let byte = (v & 0x7f) as u8;
            v >>= 7;
            if v == 0 {
                self.0.push(byte);
                return;
            }
            self.0.push(byte | 0x80);
        }
    }

    fn key(&mut self, field: u32, wire: u64) {
        self.varint((u64::from(field) << 3) | wire);
    }

    fn int(&mut self, field: u32, v: i64) {
        self.key(field, 0);
        self.varint(v as u64);
    }

    fn bytes(&mut self, field: u32, b: &[u8]) {
        self.key(field, 2);
        self.varint(b.len() as u64);
        self.0.extend_from_slice(b);
    }

    fn string(&mut self, field: u32, s: &str) {
        self.bytes(field, s.as_bytes());
    }

    fn message(&mut self, field: u32, m: Message) {
        self.bytes(field, &m.0);
    }
}

/// A graph under construction.
#[derive(Default)]
pub struct Graph {
    nodes: Vec<Message>,
    initializers: Vec<Message>,
    inputs: Vec<Message>,
    outputs: Vec<Message>,
}

fn value_info(name: &str, elem: Elem, dims: &[Dim]) -> Message {
    let mut shape = Message::default();
    for d in dims {
        let mut dim = Message::default();
        match *d {
            Fixed(v) => dim.int(DIM_VALUE, v),
            Named(p) => dim.string(DIM_PARAM, p),
        }
        shape.message(SHAPE_DIM, dim);
    }
    let mut tensor = Message::default();
    tensor.int(TYPE_TENSOR_ELEM_TYPE, elem as i64);
    tensor.message(TYPE_TENSOR_SHAPE, shape);
    let mut ty = Message::default();
    ty.message(TYPE_TENSOR, tensor);
    let mut vi = Message::default();
    vi.string(VALUE_INFO_NAME, name);
    vi.message(VALUE_INFO_TYPE, ty);
    vi
}

impl Graph {
    pub fn input(&mut self, name: &str, elem: Elem, dims: &[Dim]) -> &mut Self {
        self.inputs.push(value_info(name, elem, dims));
        self
    }

    pub fn output(&mut self, name: &str, elem: Elem, dims: &[Dim]) -> &mut Self {
        self.outputs.push(value_info(name, elem, dims));
        self
    }

    fn initializer(&mut self, name: &str, elem: Elem, dims: &[i64], raw: Vec<u8>) {
        let mut t = Message::default();
        for &d in dims {
            t.int(TENSOR_DIMS, d);
        }
        t.int(TENSOR_DATA_TYPE, elem as i64);
        t.string(TENSOR_NAME, name);
        t.bytes(TENSOR_RAW_DATA, &raw);
        self.initializers.push(t);
    }

    pub fn constant_f32(&mut self, name: &str, dims: &[i64], data: &[f32]) -> &mut Self {
        assert_eq!(dims.iter().product::<i64>() as usize, data.len(), "{name}");
        let raw = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.initializer(name, Elem::F32, dims, raw);
        self
    }

    pub fn constant_i64(&mut self, name: &str, dims: &[i64], data: &[i64]) -> &mut Self {
        assert_eq!(dims.iter().product::<i64>() as usize, data.len(), "{name}");
        let raw = data.iter().flat_map(|v| v.to_le_bytes()).collect();
        self.initializer(name, Elem::I64, dims, raw);
        self
    }

    pub fn node(
        &mut self,
        op: &str,
        inputs: &[&str],
        outputs: &[&str],
        attrs: &[Attr],
    ) -> &mut Self {
        let mut n = Message::default();
        for i in inputs {
            n.string(NODE_INPUT, i);
        }
        for o in outputs {
            n.string(NODE_OUTPUT, o);
        }
        n.string(NODE_NAME, &format!("{op}_{}", self.nodes.len()));
        n.string(NODE_OP_TYPE, op);
        for a in attrs {
            let mut m = Message::default();
            match a {
                Attr::Int(name, v) => {
                    m.string(ATTR_NAME, name);
                    m.int(ATTR_I, *v);
                    m.int(ATTR_TYPE, ATTR_TYPE_INT as i64);
                }
                Attr::Ints(name, vs) => {
                    m.string(ATTR_NAME, name);
                    for &v in vs {
                        m.int(ATTR_INTS, v);
                    }
                    m.int(ATTR_TYPE, ATTR_TYPE_INTS as i64);
                }
            }
            n.message(NODE_ATTRIBUTE, m);
        }
        self.nodes.push(n);
        self
    }

    /// The serialised `ModelProto`.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut g = Message::default();
        for n in &self.nodes {
            g.bytes(GRAPH_NODE, &n.0);
        }
        g.string(GRAPH_NAME, "test");
        for t in &self.initializers {
            g.bytes(GRAPH_INITIALIZER, &t.0);
        }
        for i in &self.inputs {
            g.bytes(GRAPH_INPUT, &i.0);
        }
        for o in &self.outputs {
            g.bytes(GRAPH_OUTPUT, &o.0);
        }
        let mut opset = Message::default();
        opset.int(OPSET_VERSION, OPSET as i64);
        let mut m = Message::default();
        m.int(MODEL_IR_VERSION, IR_VERSION as i64);
        m.string(MODEL_PRODUCER_NAME, "sfgslam-tests");
        m.message(MODEL_GRAPH, g);
        m.message(MODEL_OPSET_IMPORT, opset);
        m.0
    }

    pub fn save(&self, path: &Path) {
        std::fs::write(path, self.to_bytes()).unwrap();
    }
}
